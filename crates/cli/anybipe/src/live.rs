//! The terminal side of `anybipe run`: event lines, and while jobs run one progress bar per
//! candidate (stage, training iteration, env-steps/s, E_train) under a line with the iteration's
//! ETA. Without a terminal the bars are hidden and only the event lines are printed.
use anybipe_orchestrator::{LiveView, Observer};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::time::Instant;

pub struct Terminal {
    multi: MultiProgress,
    header: Option<ProgressBar>,
    bars: BTreeMap<String, ProgressBar>,
    t0: Instant,
}

impl Terminal {
    pub fn new(t0: Instant) -> Self {
        Self {
            multi: MultiProgress::new(),
            header: None,
            bars: BTreeMap::new(),
            t0,
        }
    }

    fn clear(&mut self) {
        for (_, b) in std::mem::take(&mut self.bars) {
            b.finish_and_clear();
            self.multi.remove(&b);
        }
        if let Some(h) = self.header.take() {
            h.finish_and_clear();
            self.multi.remove(&h);
        }
    }
}

fn eta(s: f64) -> String {
    if s >= 3600.0 {
        format!(
            "{:.0} h {:02.0} min",
            (s / 3600.0).floor(),
            (s % 3600.0) / 60.0
        )
    } else {
        format!("{:.0} min {:02.0} s", (s / 60.0).floor(), s % 60.0)
    }
}

impl Observer for Terminal {
    fn event(&mut self, line: &str) {
        let line = format!("[{:>6.0} s] {line}", self.t0.elapsed().as_secs_f64());
        if self.multi.is_hidden() {
            println!("{line}");
        } else {
            // A new stage: the bars of the last one go.
            self.clear();
            let _ = self.multi.println(line);
        }
    }

    fn live(&mut self, view: &LiveView) {
        if self.multi.is_hidden() {
            return;
        }
        let header = self.header.get_or_insert_with(|| {
            let h = self.multi.add(ProgressBar::new_spinner());
            h.set_style(ProgressStyle::with_template("{spinner} {msg}").expect("valid template"));
            h
        });
        header.set_message(format!(
            "{}: {} running, {} queued{}",
            view.iteration
                .map_or("reference reward".into(), |i| format!("iteration {i}")),
            view.jobs.len(),
            view.queued,
            view.eta_s
                .map_or(String::new(), |s| format!(", training ETA {}", eta(s)))
        ));
        header.tick();
        let names: Vec<String> = view
            .jobs
            .iter()
            .map(|j| format!("{}:{}", j.stage, j.name))
            .collect();
        let gone: Vec<String> = self
            .bars
            .keys()
            .filter(|k| !names.contains(k))
            .cloned()
            .collect();
        for k in gone {
            if let Some(b) = self.bars.remove(&k) {
                b.finish_and_clear();
                self.multi.remove(&b);
            }
        }
        for (key, j) in names.iter().zip(&view.jobs) {
            let bar = self.bars.entry(key.clone()).or_insert_with(|| {
                let b = self
                    .multi
                    .add(ProgressBar::new(j.target.unwrap_or(0) as u64));
                let template = if j.target.is_some() {
                    "  {prefix:<20} {bar:25} {pos:>5}/{len:<5} {msg}"
                } else {
                    "  {prefix:<20} {spinner} {msg}"
                };
                b.set_style(ProgressStyle::with_template(template).expect("valid template"));
                b.set_prefix(if j.name == j.stage.name() {
                    j.stage.name().to_string()
                } else {
                    format!("{} {}", j.stage, j.name)
                });
                b
            });
            match &j.progress {
                Some(p) => {
                    bar.set_position(p.iteration as u64);
                    bar.set_message(format!(
                        "{:>6.0} steps/s  E_train {:.3}  reward {:>8.2}",
                        p.env_steps_per_s, p.mean_success, p.mean_reward
                    ));
                }
                None => {
                    bar.set_message(format!("{:.0} s", j.elapsed_s));
                    bar.tick();
                }
            }
        }
    }
}
