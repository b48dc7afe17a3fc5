//! How many threads a network's products may use, and how the actor and the critic run side by
//! side.
/// How many threads the matrix products (and the large element-wise passes) may use.
///
/// `Par::Seq` runs on the calling thread and is bit-for-bit reproducible. `Par::Threads(n)` runs
/// `gemm` with `gemm::Parallelism::Rayon(n)` on the *current* rayon pool (the global one unless the
/// call is made inside `ThreadPool::install`); `Threads(0)` means "as many as that pool has" and
/// `Threads(1)` is the same as `Seq`. The element-wise passes give identical results either way;
/// only the matrix products may round differently between `Seq` and `Threads`.
///
/// PPO does not thread inside a network: its loss runs the actor and the critic side by side on
/// `Seq` (faster on small networks, and a run then trains the same at any thread count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Par {
    Seq,
    Threads(usize),
}

impl Par {
    /// The matching `gemm` setting.
    pub fn to_gemm(self) -> gemm::Parallelism {
        match self {
            Par::Seq | Par::Threads(1) => gemm::Parallelism::None,
            Par::Threads(n) => gemm::Parallelism::Rayon(n),
        }
    }

    /// Runs `a` and `b` side by side when this stands for two or more threads, else one after
    /// the other: how PPO runs its actor and critic (each on `Seq`).
    pub fn join<RA: Send, RB: Send>(
        self,
        a: impl FnOnce() -> RA + Send,
        b: impl FnOnce() -> RB + Send,
    ) -> (RA, RB) {
        if self.threads() > 1 {
            rayon::join(a, b)
        } else {
            (a(), b())
        }
    }

    /// The number of threads this stands for (at least 1).
    pub fn threads(self) -> usize {
        match self {
            Par::Seq => 1,
            Par::Threads(0) => rayon::current_num_threads().max(1),
            Par::Threads(n) => n,
        }
    }
}
