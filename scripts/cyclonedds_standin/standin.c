/*
 * A stand-in Unitree robot for anybipe's deployment tests, in C on CycloneDDS 0.10 (the DDS that
 * Unitree's SDK2 ships), with the SDK's low-level messages compiled by idlc from
 * unitree_go.idl / unitree_hg.idl. It does over DDS what scripts/unitree_standin.py does:
 *
 *   - publishes `rt/lowstate` at 500 Hz (a 2 ms step, the robots' own rate) with the CRC the
 *     robot computes (hg: `mode_machine = 5`);
 *   - subscribes `rt/lowcmd`, counts and drops every command whose CRC is wrong, and applies the
 *     newest accepted one through each motor's PD, tau = kp (q_cmd - q) + kd (dq_cmd - dq) + tau,
 *     clamped to the actuator's torque limit (a motor in mode 0 gives no torque);
 *   - moves each joint as a rotor of its own (the base held in a gantry, so the joints do not
 *     couple): an inertia (0.05 kg m^2 unless the robot description says otherwise) with a
 *     little viscous damping, integrated semi-implicitly and stopped at the joint's range;
 *   - at the end (its duration, SIGTERM or SIGINT) writes what it saw as JSON (--status), with
 *     the keys of the Python stand-in's status.
 *
 * The robot description (--robot-desc) is a plain text file, one item a line, `#` comments:
 *
 *   family go                      # go: unitree_go messages (20 slots); hg: unitree_hg (35)
 *   joint NAME SLOT LO HI TAU_MAX  # per joint, in policy order: its motor slot, its range
 *                                  # (rad; -inf inf when unlimited), its torque limit (N m)
 *   inertia 0.05                   # optional: every joint's rotor inertia (kg m^2)
 *   damping 0.1                    # optional: every joint's viscous damping (N m s / rad)
 *
 * `--check-vectors FILE` instead encodes the messages of the Rust tests' fixture
 * (crates/deploy/tests/fixtures/unitree_sdk_vectors.json, made with Unitree's
 * Python SDK) with CycloneDDS's own serializer and the robot's CRC, and compares both.
 */
#define _GNU_SOURCE
#include <dds/dds.h>
#include <dds/ddsi/ddsi_cdrstream.h>
#include <dds/ddsi/q_protocol.h>
#include <dds/version.h>

#include <ctype.h>
#include <errno.h>
#include <getopt.h>
#include <ifaddrs.h>
#include <math.h>
#include <net/if.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "unitree_go.h"
#include "unitree_hg.h"

/* The C layout the robot's CRC runs over: natural alignment, every struct a multiple of 4,
 * the crc the last word. The sizes are those of the SDK's own CRC packing. */
_Static_assert(sizeof(unitree_go_msg_dds__LowCmd_) == 812, "go LowCmd_ layout");
_Static_assert(sizeof(unitree_go_msg_dds__LowState_) == 1180, "go LowState_ layout");
_Static_assert(sizeof(unitree_hg_msg_dds__LowCmd_) == 1004, "hg LowCmd_ layout");
_Static_assert(sizeof(unitree_hg_msg_dds__LowState_) == 2092, "hg LowState_ layout");
_Static_assert(offsetof(unitree_go_msg_dds__LowCmd_, crc) == 812 - 4, "go LowCmd_ crc last");
_Static_assert(offsetof(unitree_go_msg_dds__LowState_, crc) == 1180 - 4, "go LowState_ crc");
_Static_assert(offsetof(unitree_hg_msg_dds__LowCmd_, crc) == 1004 - 4, "hg LowCmd_ crc last");
_Static_assert(offsetof(unitree_hg_msg_dds__LowState_, crc) == 2092 - 4, "hg LowState_ crc");

#define RATE_HZ 500.0
#define MAX_JOINTS 35

/* ---- the robot's CRC ---------------------------------------------------------------------- */

/* CRC-32/MPEG-2 (polynomial 0x04C11DB7, all ones to start, no reflection, no final xor) over
 * the message's memory read as 32-bit words (little-endian hosts, as the robot's), most
 * significant bit first, every word but the last: the crc field itself. */
static uint32_t robot_crc(const void *msg, size_t size)
{
  const unsigned char *p = msg;
  uint32_t crc = 0xFFFFFFFFu;
  for (size_t w = 0; w + 1 < size / 4; w++) {
    uint32_t word;
    memcpy(&word, p + 4 * w, 4);
    for (int bit = 31; bit >= 0; bit--) {
      uint32_t top = crc >> 31;
      crc <<= 1;
      if (top != ((word >> bit) & 1u))
        crc ^= 0x04C11DB7u;
    }
  }
  return crc;
}

static uint32_t crc_field(const void *msg, size_t size)
{
  uint32_t c;
  memcpy(&c, (const unsigned char *)msg + size - 4, 4);
  return c;
}

static void set_crc(void *msg, size_t size)
{
  uint32_t c = robot_crc(msg, size);
  memcpy((unsigned char *)msg + size - 4, &c, 4);
}

/* ---- the two message families ------------------------------------------------------------- */

enum family { GO, HG };

struct motor_cmd {
  uint8_t mode;
  float q, dq, tau, kp, kd;
};

union low_cmd {
  unitree_go_msg_dds__LowCmd_ go;
  unitree_hg_msg_dds__LowCmd_ hg;
};

union low_state {
  unitree_go_msg_dds__LowState_ go;
  unitree_hg_msg_dds__LowState_ hg;
};

static int family_slots(enum family f) { return f == GO ? 20 : 35; }
static size_t cmd_size(enum family f)
{
  return f == GO ? sizeof(unitree_go_msg_dds__LowCmd_) : sizeof(unitree_hg_msg_dds__LowCmd_);
}
static size_t state_size(enum family f)
{
  return f == GO ? sizeof(unitree_go_msg_dds__LowState_) : sizeof(unitree_hg_msg_dds__LowState_);
}
static const dds_topic_descriptor_t *cmd_desc(enum family f)
{
  return f == GO ? &unitree_go_msg_dds__LowCmd__desc : &unitree_hg_msg_dds__LowCmd__desc;
}
static const dds_topic_descriptor_t *state_desc(enum family f)
{
  return f == GO ? &unitree_go_msg_dds__LowState__desc : &unitree_hg_msg_dds__LowState__desc;
}

static struct motor_cmd motor_of(enum family f, const union low_cmd *c, int slot)
{
  struct motor_cmd m;
  if (f == GO) {
    const unitree_go_msg_dds__MotorCmd_ *x = &c->go.motor_cmd[slot];
    m = (struct motor_cmd){x->mode, x->q, x->dq, x->tau, x->kp, x->kd};
  } else {
    const unitree_hg_msg_dds__MotorCmd_ *x = &c->hg.motor_cmd[slot];
    m = (struct motor_cmd){x->mode, x->q, x->dq, x->tau, x->kp, x->kd};
  }
  return m;
}

/* ---- the robot description ---------------------------------------------------------------- */

struct joint {
  char name[96];
  int slot;
  double lo, hi, tau_max;
  double q, dq, tau;
};

struct robot {
  enum family family;
  int n;
  struct joint j[MAX_JOINTS];
  double inertia, damping;
};

static void die(const char *fmt, ...) __attribute__((noreturn, format(printf, 1, 2)));
static void die(const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  fputs("cyclonedds stand-in: ", stderr);
  vfprintf(stderr, fmt, ap);
  fputc('\n', stderr);
  va_end(ap);
  exit(2);
}

static void read_robot(const char *path, struct robot *r)
{
  FILE *f = fopen(path, "r");
  if (!f)
    die("cannot read the robot description %s: %s", path, strerror(errno));
  memset(r, 0, sizeof *r);
  r->inertia = 0.05;
  r->damping = 0.1;
  bool have_family = false;
  char line[512];
  int lineno = 0;
  while (fgets(line, sizeof line, f)) {
    lineno++;
    char *hash = strchr(line, '#');
    if (hash)
      *hash = '\0';
    char key[32], word[96];
    if (sscanf(line, "%31s", key) != 1)
      continue;
    if (strcmp(key, "family") == 0) {
      if (sscanf(line, "%*s %95s", word) != 1 || (strcmp(word, "go") && strcmp(word, "hg")))
        die("%s:%d: `family go` or `family hg`", path, lineno);
      r->family = strcmp(word, "go") == 0 ? GO : HG;
      have_family = true;
    } else if (strcmp(key, "joint") == 0) {
      if (r->n == MAX_JOINTS)
        die("%s:%d: more than %d joints", path, lineno, MAX_JOINTS);
      struct joint *j = &r->j[r->n];
      if (sscanf(line, "%*s %95s %d %lf %lf %lf", j->name, &j->slot, &j->lo, &j->hi,
                 &j->tau_max) != 5)
        die("%s:%d: `joint NAME SLOT LO HI TAU_MAX`", path, lineno);
      if (!(j->lo <= j->hi) || !(j->tau_max >= 0.0))
        die("%s:%d: joint %s: a range lo <= hi and a torque limit >= 0", path, lineno, j->name);
      r->n++;
    } else if (strcmp(key, "inertia") == 0 || strcmp(key, "damping") == 0) {
      double v;
      if (sscanf(line, "%*s %lf", &v) != 1 || !(v >= 0.0) || (key[0] == 'i' && !(v > 0.0)))
        die("%s:%d: `%s VALUE` (a positive number)", path, lineno, key);
      *(key[0] == 'i' ? &r->inertia : &r->damping) = v;
    } else {
      die("%s:%d: unknown item `%s` (family, joint, inertia, damping)", path, lineno, key);
    }
  }
  fclose(f);
  if (!have_family)
    die("%s: no `family` line", path);
  if (r->n == 0)
    die("%s: no joints", path);
  for (int a = 0; a < r->n; a++) {
    if (r->j[a].slot < 0 || r->j[a].slot >= family_slots(r->family))
      die("%s: joint %s: motor %d is past the %d slots of %s messages", path, r->j[a].name,
          r->j[a].slot, family_slots(r->family), r->family == GO ? "unitree_go" : "unitree_hg");
    for (int b = 0; b < a; b++)
      if (r->j[a].slot == r->j[b].slot)
        die("%s: joints %s and %s both name motor %d", path, r->j[b].name, r->j[a].name,
            r->j[a].slot);
  }
}

/* ---- what the subscriber saw (the listener runs on CycloneDDS's receive thread) ----------- */

static struct {
  pthread_mutex_t lock;
  enum family family;
  union low_cmd latest;
  bool have;
  uint64_t accepted, rejected;
  double t0;
} rx = {.lock = PTHREAD_MUTEX_INITIALIZER};

static double now_s(void)
{
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void on_cmd(dds_entity_t reader, void *arg)
{
  (void)arg;
  for (;;) {
    union low_cmd msg;
    /* Zeroed first: the CRC runs over the struct's memory, padding included. */
    memset(&msg, 0, sizeof msg);
    void *samples[1] = {&msg};
    dds_sample_info_t info;
    dds_return_t n = dds_take(reader, samples, &info, 1, 1);
    if (n <= 0)
      break;
    if (!info.valid_data)
      continue;
    size_t size = cmd_size(rx.family);
    bool ok = robot_crc(&msg, size) == crc_field(&msg, size);
    pthread_mutex_lock(&rx.lock);
    if (ok) {
      if (rx.accepted == 0)
        printf("t=%.3f s: first accepted command on rt/lowcmd\n", now_s() - rx.t0);
      rx.accepted++;
      rx.latest = msg;
      rx.have = true;
    } else {
      if (rx.rejected == 0)
        printf("t=%.3f s: a command with a wrong CRC on rt/lowcmd (rejected)\n", now_s() - rx.t0);
      rx.rejected++;
    }
    pthread_mutex_unlock(&rx.lock);
    fflush(stdout);
  }
}

static void on_cmd_matched(dds_entity_t reader, const dds_subscription_matched_status_t s,
                           void *arg)
{
  (void)reader;
  (void)arg;
  printf("t=%.3f s: rt/lowcmd: %u writer(s) matched\n", now_s() - rx.t0, s.current_count);
  fflush(stdout);
}

static void on_state_matched(dds_entity_t writer, const dds_publication_matched_status_t s,
                             void *arg)
{
  (void)writer;
  (void)arg;
  printf("t=%.3f s: rt/lowstate: %u reader(s) matched\n", now_s() - rx.t0, s.current_count);
  fflush(stdout);
}

/* ---- the DDS configuration ---------------------------------------------------------------- */

/* Whether `name` is a loopback interface (loopback has no MULTICAST flag). */
static bool is_loopback(const char *name)
{
  struct ifaddrs *all, *a;
  bool found = false, loop = false;
  if (getifaddrs(&all) != 0)
    return strcmp(name, "lo") == 0;
  for (a = all; a; a = a->ifa_next)
    if (a->ifa_name && strcmp(a->ifa_name, name) == 0) {
      found = true;
      loop = loop || (a->ifa_flags & IFF_LOOPBACK);
    }
  freeifaddrs(all);
  if (!found)
    die("no network interface `%s` on this machine", name);
  return loop;
}

/* The configuration Unitree's SDK gives CycloneDDS (the one named interface), plus, on
 * loopback only, a participant index and the local peer: `lo` has no MULTICAST flag, so the
 * discovery goes by unicast to 127.0.0.1. Elsewhere discovery stays multicast, as on a robot. */
static char *dds_config(const char *interface)
{
  static char xml[1024];
  const char *loopback = is_loopback(interface)
                             ? "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
                               "<Peers><Peer Address=\"127.0.0.1\"/></Peers></Discovery>"
                             : "";
  int n = snprintf(xml, sizeof xml,
                   "<CycloneDDS><Domain Id=\"any\"><General><Interfaces>"
                   "<NetworkInterface name=\"%s\" priority=\"default\" multicast=\"default\"/>"
                   "</Interfaces></General>%s</Domain></CycloneDDS>",
                   interface, loopback);
  if (n < 0 || (size_t)n >= sizeof xml)
    die("interface name too long: %s", interface);
  return xml;
}

/* ---- the status JSON ---------------------------------------------------------------------- */

static void json_num(FILE *f, double v)
{
  if (!isfinite(v)) {
    fputs("null", f);
    return;
  }
  char buf[64];
  snprintf(buf, sizeof buf, "%.9g", v);
  fputs(buf, f);
  if (!strpbrk(buf, ".eE"))
    fputs(".0", f);
}

struct seen {
  double max_kp;
  bool have;
  double last_kp[MAX_JOINTS], last_q[MAX_JOINTS];
  int modes[MAX_JOINTS];
  int mode_machine;
  uint64_t ticks;
};

static void write_status(const char *path, const struct robot *r, const struct seen *s,
                         uint64_t accepted, uint64_t rejected)
{
  char tmp[4096];
  snprintf(tmp, sizeof tmp, "%s.part", path);
  FILE *f = fopen(tmp, "w");
  if (!f)
    die("cannot write the status %s: %s", tmp, strerror(errno));
  fprintf(f, "{\"accepted\": %llu, \"rejected\": %llu, \"max_kp\": ",
          (unsigned long long)accepted, (unsigned long long)rejected);
  json_num(f, s->max_kp);
  const char *names[3] = {"last_kp", "last_q", "modes"};
  for (int k = 0; k < 3; k++) {
    fprintf(f, ", \"%s\": [", names[k]);
    for (int i = 0; s->have && i < r->n; i++) {
      if (i)
        fputs(", ", f);
      if (k == 2)
        fprintf(f, "%d", s->modes[i]);
      else
        json_num(f, k == 0 ? s->last_kp[i] : s->last_q[i]);
    }
    fputs("]", f);
  }
  if (r->family == HG && s->have)
    fprintf(f, ", \"mode_machine\": %d", s->mode_machine);
  fprintf(f, ", \"ticks\": %llu}\n", (unsigned long long)s->ticks);
  if (fclose(f) != 0 || rename(tmp, path) != 0)
    die("cannot write the status %s: %s", path, strerror(errno));
}

/* ---- the fixture check (--check-vectors) -------------------------------------------------- */

/* The bytes `msg` has on the wire: XCDR1 little-endian by CycloneDDS's serializer, without the
 * 4-byte encapsulation header. */
static size_t cdr_of(const void *msg, const dds_topic_descriptor_t *desc, unsigned char *out,
                     size_t cap)
{
  dds_ostreamLE_t os;
  dds_ostreamLE_init(&os, 0, CDR_ENC_VERSION_1);
  dds_stream_writeLE(&os, (const char *)msg, desc->m_ops);
  size_t n = os.x.m_index;
  if (n <= cap)
    memcpy(out, os.x.m_buffer, n);
  dds_ostreamLE_fini(&os);
  return n;
}

/* `"crc"` and `"cdr"` of the entry `key` of the fixture (a small JSON file of a known shape). */
static bool fixture_entry(const char *text, const char *key, uint32_t *crc, unsigned char *cdr,
                          size_t cap, size_t *len)
{
  char quoted[64];
  snprintf(quoted, sizeof quoted, "\"%s\"", key);
  const char *e = strstr(text, quoted);
  if (!e)
    return false;
  const char *c = strstr(e, "\"crc\"");
  const char *d = strstr(e, "\"cdr\"");
  if (!c || !d)
    return false;
  c = strchr(c + 5, ':');
  d = strchr(d + 5, '"');
  if (!c || !d)
    return false;
  *crc = (uint32_t)strtoul(c + 1, NULL, 10);
  d++;
  size_t n = 0;
  while (isxdigit((unsigned char)d[0]) && isxdigit((unsigned char)d[1]) && n < cap) {
    char byte[3] = {d[0], d[1], 0};
    cdr[n++] = (unsigned char)strtoul(byte, NULL, 16);
    d += 2;
  }
  *len = n;
  return *d == '"';
}

static bool check_one(const char *text, const char *key, void *msg, size_t size,
                      const dds_topic_descriptor_t *desc)
{
  static unsigned char sdk[8192], ours[8192];
  uint32_t sdk_crc;
  size_t sdk_len;
  if (!fixture_entry(text, key, &sdk_crc, sdk, sizeof sdk, &sdk_len) || sdk_len < 4) {
    printf("%s: not in the fixture\n", key);
    return false;
  }
  uint32_t crc = robot_crc(msg, size);
  memcpy((unsigned char *)msg + size - 4, &sdk_crc, 4);
  size_t n = cdr_of(msg, desc, ours, sizeof ours);
  bool header = sdk[0] == 0 && sdk[1] == 1;
  bool bytes = n == sdk_len - 4 && memcmp(ours, sdk + 4, n) == 0;
  printf("%s (%s): CRC %08x (SDK %08x) %s; %zu CDR bytes (SDK %zu) %s\n", key, desc->m_typename,
         crc, sdk_crc, crc == sdk_crc ? "ok" : "DIFFERENT", n, sdk_len - 4,
         bytes && header ? "identical" : "DIFFERENT");
  return crc == sdk_crc && bytes && header;
}

static int check_vectors(const char *path)
{
  FILE *f = fopen(path, "r");
  if (!f)
    die("cannot read %s: %s", path, strerror(errno));
  static char text[1 << 16];
  size_t len = fread(text, 1, sizeof text - 1, f);
  text[len] = '\0';
  fclose(f);
  bool ok = true;
  /* The messages of crates/deploy/tests/unitree_wire.rs. */
  unitree_go_msg_dds__LowCmd_ gc;
  memset(&gc, 0, sizeof gc);
  gc.head[0] = 0xFE, gc.head[1] = 0xEF, gc.level_flag = 0xFF;
  for (int i = 0; i < 20; i++) {
    gc.motor_cmd[i].mode = 1;
    gc.motor_cmd[i].q = (float)(0.1 * i);
    gc.motor_cmd[i].kp = 60.0f;
    gc.motor_cmd[i].kd = 1.5f;
  }
  ok &= check_one(text, "go LowCmd", &gc, sizeof gc, &unitree_go_msg_dds__LowCmd__desc);
  unitree_go_msg_dds__LowState_ gs;
  memset(&gs, 0, sizeof gs);
  gs.head[0] = 0xFE, gs.head[1] = 0xEF, gs.level_flag = 0xFF, gs.tick = 123456;
  gs.imu_state.quaternion[0] = 1.0f;
  gs.imu_state.temperature = 40;
  for (int i = 0; i < 20; i++) {
    gs.motor_state[i].q = (float)(0.01 * i);
    gs.motor_state[i].temperature = 30;
  }
  ok &= check_one(text, "go LowState", &gs, sizeof gs, &unitree_go_msg_dds__LowState__desc);
  unitree_hg_msg_dds__LowCmd_ hc;
  memset(&hc, 0, sizeof hc);
  hc.mode_machine = 5;
  for (int i = 0; i < 35; i++) {
    hc.motor_cmd[i].mode = 1;
    hc.motor_cmd[i].q = (float)(0.1 * i);
    hc.motor_cmd[i].kp = 40.0f;
    hc.motor_cmd[i].kd = 1.0f;
  }
  ok &= check_one(text, "hg LowCmd", &hc, sizeof hc, &unitree_hg_msg_dds__LowCmd__desc);
  unitree_hg_msg_dds__LowState_ hs;
  memset(&hs, 0, sizeof hs);
  hs.mode_machine = 5, hs.tick = 123456;
  hs.imu_state.quaternion[0] = 1.0f;
  hs.imu_state.temperature = 40;
  for (int i = 0; i < 35; i++) {
    hs.motor_state[i].q = (float)(0.01 * i);
    hs.motor_state[i].temperature[0] = 30;
    hs.motor_state[i].temperature[1] = 31;
  }
  ok &= check_one(text, "hg LowState", &hs, sizeof hs, &unitree_hg_msg_dds__LowState__desc);
  /* All-zero messages: the CRCs the SDK gives (unitree_wire.rs). */
  static union {
    union low_cmd c;
    union low_state s;
  } zero;
  const struct {
    const char *name;
    size_t size;
    uint32_t crc;
  } zeros[4] = {
      {"go LowCmd", sizeof(unitree_go_msg_dds__LowCmd_), 0x4b5a4880u},
      {"go LowState", sizeof(unitree_go_msg_dds__LowState_), 0x85f11ea6u},
      {"hg LowCmd", sizeof(unitree_hg_msg_dds__LowCmd_), 0xfe172f9fu},
      {"hg LowState", sizeof(unitree_hg_msg_dds__LowState_), 0xd64bb04au},
  };
  for (int k = 0; k < 4; k++) {
    uint32_t crc = robot_crc(&zero, zeros[k].size);
    printf("zero %s: CRC %08x (SDK %08x) %s\n", zeros[k].name, crc, zeros[k].crc,
           crc == zeros[k].crc ? "ok" : "DIFFERENT");
    ok &= crc == zeros[k].crc;
  }
  printf("%s\n", ok ? "all vectors match Unitree's SDK" : "MISMATCH with Unitree's SDK");
  return ok ? 0 : 1;
}

/* ---- the robot ------------------------------------------------------------------------------ */

static volatile sig_atomic_t stop_requested;
static void on_signal(int sig) { (void)sig, stop_requested = 1; }

/* CycloneDDS 0.10 wakes its receive threads at shutdown with a packet to itself; when the
 * interface is down (the netns test sets the robot's link down) that packet cannot be sent and
 * the shutdown waits for ever. The status is written by then: leave without it. */
static void on_shutdown_timeout(int sig)
{
  static const char msg[] = "cyclonedds stand-in: CycloneDDS did not shut down in 3 s "
                            "(its interface down?): leaving without it\n";
  (void)sig;
  if (write(STDERR_FILENO, msg, sizeof msg - 1) < 0) {
  }
  _exit(0);
}

static void usage(FILE *f)
{
  fputs("usage: standin --robot-desc FILE [--domain N] [--interface IF] [--duration S]\n"
        "               [--silent-after S] [--start-offset RAD] [--status FILE]\n"
        "       standin --check-vectors unitree_sdk_vectors.json\n"
        "A stand-in Unitree robot on CycloneDDS " DDS_VERSION " (see the top of standin.c).\n",
        f);
}

static double number(const char *opt, const char *v)
{
  char *end;
  double x = strtod(v, &end);
  if (end == v || *end != '\0' || !isfinite(x))
    die("%s: not a number: %s", opt, v);
  return x;
}

int main(int argc, char **argv)
{
  const char *desc_path = NULL, *interface = "lo", *status_path = NULL;
  long domain = 1;
  double duration = 10.0, silent_after = -1.0, start_offset = 0.0;
  static const struct option opts[] = {
      {"robot-desc", required_argument, 0, 'r'},   {"domain", required_argument, 0, 'd'},
      {"interface", required_argument, 0, 'i'},    {"duration", required_argument, 0, 't'},
      {"silent-after", required_argument, 0, 's'}, {"start-offset", required_argument, 0, 'o'},
      {"status", required_argument, 0, 'S'},       {"check-vectors", required_argument, 0, 'V'},
      {"help", no_argument, 0, 'h'},               {0, 0, 0, 0},
  };
  int c;
  while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
    switch (c) {
    case 'r': desc_path = optarg; break;
    case 'd': {
      char *end;
      domain = strtol(optarg, &end, 10);
      if (*end || domain < 0 || domain > 232)
        die("--domain: a DDS domain 0..232, not %s", optarg);
      break;
    }
    case 'i': interface = optarg; break;
    case 't': duration = number("--duration", optarg); break;
    case 's': silent_after = number("--silent-after", optarg); break;
    case 'o': start_offset = number("--start-offset", optarg); break;
    case 'S': status_path = optarg; break;
    case 'V': return check_vectors(optarg);
    case 'h': usage(stdout); return 0;
    default: usage(stderr); return 2;
    }
  }
  if (optind < argc || !desc_path) {
    usage(stderr);
    return 2;
  }

  static struct robot r;
  read_robot(desc_path, &r);
  for (int k = 0; k < r.n; k++) {
    struct joint *j = &r.j[k];
    double mid = 0.5 * (j->lo + j->hi);
    if (!isfinite(mid))
      mid = 0.0;
    /* As the Python stand-in: this far from 0 towards the middle of the range. */
    j->q = start_offset != 0.0 ? copysign(start_offset, mid) : 0.0;
    j->q = fmin(fmax(j->q, j->lo), j->hi);
  }
  rx.family = r.family;

  struct sigaction sa;
  memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, NULL);
  sigaction(SIGINT, &sa, NULL);

  rx.t0 = now_s();
  const char *xml = dds_config(interface);
  dds_entity_t dom = dds_create_domain((dds_domainid_t)domain, xml);
  if (dom < 0)
    die("CycloneDDS domain %ld on %s: %s (config %s)", domain, interface, dds_strretcode(dom),
        xml);
  dds_entity_t pp = dds_create_participant((dds_domainid_t)domain, NULL, NULL);
  if (pp < 0)
    die("DDS participant: %s", dds_strretcode(pp));
  dds_entity_t state_topic = dds_create_topic(pp, state_desc(r.family), "rt/lowstate", NULL, NULL);
  dds_entity_t cmd_topic = dds_create_topic(pp, cmd_desc(r.family), "rt/lowcmd", NULL, NULL);
  if (state_topic < 0 || cmd_topic < 0)
    die("topics: %s", dds_strretcode(state_topic < 0 ? state_topic : cmd_topic));
  /* The SDK's QoS: CycloneDDS's defaults (a best-effort keep-last-1 reader, a reliable
   * keep-last-1 writer). */
  dds_listener_t *rl = dds_create_listener(NULL);
  dds_lset_data_available(rl, on_cmd);
  dds_lset_subscription_matched(rl, on_cmd_matched);
  dds_entity_t reader = dds_create_reader(pp, cmd_topic, NULL, rl);
  dds_delete_listener(rl);
  dds_listener_t *wl = dds_create_listener(NULL);
  dds_lset_publication_matched(wl, on_state_matched);
  dds_entity_t writer = dds_create_writer(pp, state_topic, NULL, wl);
  dds_delete_listener(wl);
  if (reader < 0 || writer < 0)
    die("reader/writer: %s", dds_strretcode(reader < 0 ? reader : writer));
  printf("cyclonedds stand-in (CycloneDDS %s): %s family (%s), %d joints, domain %ld on %s%s, "
         "rt/lowstate at %.0f Hz\n",
         DDS_VERSION, r.family == GO ? "go" : "hg", state_desc(r.family)->m_typename, r.n, domain,
         interface, is_loopback(interface) ? " (unicast discovery to 127.0.0.1)" : "", RATE_HZ);
  fflush(stdout);

  const double dt = 1.0 / RATE_HZ;
  static union low_state st;
  static union low_cmd cmd;
  struct seen seen = {0};
  size_t ssize = state_size(r.family);
  double start = now_s();
  bool said_silent = false;
  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  while (!stop_requested && now_s() - start < duration) {
    pthread_mutex_lock(&rx.lock);
    bool have = rx.have;
    if (have)
      cmd = rx.latest;
    pthread_mutex_unlock(&rx.lock);
    /* Each joint: the motor's PD on the newest accepted command, then one semi-implicit step
     * (velocity first, then position with the new velocity), stopped at the range. */
    for (int k = 0; k < r.n; k++) {
      struct joint *j = &r.j[k];
      double tau = 0.0;
      if (have) {
        struct motor_cmd m = motor_of(r.family, &cmd, j->slot);
        if (m.mode != 0)
          tau = m.kp * (m.q - j->q) + m.kd * (m.dq - j->dq) + m.tau;
      }
      if (!isfinite(tau))
        tau = 0.0;
      j->tau = fmin(fmax(tau, -j->tau_max), j->tau_max);
      j->dq += dt * (j->tau - r.damping * j->dq) / r.inertia;
      j->q += dt * j->dq;
      if (j->q < j->lo) {
        j->q = j->lo;
        j->dq = fmax(j->dq, 0.0);
      } else if (j->q > j->hi) {
        j->q = j->hi;
        j->dq = fmin(j->dq, 0.0);
      }
    }
    if (have) {
      seen.have = true;
      for (int k = 0; k < r.n; k++) {
        struct motor_cmd m = motor_of(r.family, &cmd, r.j[k].slot);
        seen.max_kp = fmax(seen.max_kp, m.kp);
        seen.last_kp[k] = m.kp;
        seen.last_q[k] = m.q;
        seen.modes[k] = m.mode;
      }
      if (r.family == HG)
        seen.mode_machine = cmd.hg.mode_machine;
    }
    bool silent = silent_after >= 0.0 && now_s() - start > silent_after;
    if (silent && !said_silent) {
      printf("t=%.3f s: silent from now on (--silent-after %g): no more rt/lowstate\n",
             now_s() - rx.t0, silent_after);
      fflush(stdout);
      said_silent = true;
    }
    if (!silent) {
      seen.ticks++;
      memset(&st, 0, sizeof st);
      if (r.family == GO) {
        unitree_go_msg_dds__LowState_ *s = &st.go;
        s->tick = (uint32_t)seen.ticks;
        s->imu_state.quaternion[0] = 1.0f;
        s->imu_state.accelerometer[2] = 9.81f;
        for (int k = 0; k < r.n; k++) {
          s->motor_state[r.j[k].slot].q = (float)r.j[k].q;
          s->motor_state[r.j[k].slot].dq = (float)r.j[k].dq;
          s->motor_state[r.j[k].slot].tau_est = (float)r.j[k].tau;
        }
      } else {
        unitree_hg_msg_dds__LowState_ *s = &st.hg;
        s->mode_machine = 5;
        s->tick = (uint32_t)seen.ticks;
        s->imu_state.quaternion[0] = 1.0f;
        s->imu_state.accelerometer[2] = 9.81f;
        for (int k = 0; k < r.n; k++) {
          s->motor_state[r.j[k].slot].q = (float)r.j[k].q;
          s->motor_state[r.j[k].slot].dq = (float)r.j[k].dq;
          s->motor_state[r.j[k].slot].tau_est = (float)r.j[k].tau;
        }
      }
      set_crc(&st, ssize);
      dds_return_t w = dds_write(writer, &st);
      if (w < 0)
        fprintf(stderr, "cyclonedds stand-in: write: %s\n", dds_strretcode(w));
    }
    /* The next step at an absolute time (no drift); after a long stall, start again from now. */
    next.tv_nsec += (long)(dt * 1e9);
    while (next.tv_nsec >= 1000000000L) {
      next.tv_nsec -= 1000000000L;
      next.tv_sec++;
    }
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    if ((double)(t.tv_sec - next.tv_sec) + 1e-9 * (double)(t.tv_nsec - next.tv_nsec) > 0.1)
      next = t;
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR &&
           !stop_requested) {
    }
  }

  pthread_mutex_lock(&rx.lock);
  uint64_t accepted = rx.accepted, rejected = rx.rejected;
  pthread_mutex_unlock(&rx.lock);
  printf("t=%.3f s: end (%s): %llu accepted, %llu rejected, %llu states published\n",
         now_s() - rx.t0, stop_requested ? "signal" : "duration", (unsigned long long)accepted,
         (unsigned long long)rejected, (unsigned long long)seen.ticks);
  fflush(stdout);
  if (status_path)
    write_status(status_path, &r, &seen, accepted, rejected);
  sa.sa_handler = on_shutdown_timeout;
  sigaction(SIGALRM, &sa, NULL);
  alarm(3);
  dds_delete(DDS_CYCLONEDDS_HANDLE);
  return 0;
}
