// Crash safety (issue 7): sph-run is killed with SIGKILL at several moments (while a snapshot is
// being written, between a snapshot and its XDMF index entry, inside a step, while a resumed run
// sets up its logs, right after a rename) and resumed with `--resume latest` each time. After every
// kill, every snapshot on disk under its final name and every snapshot listed in snapshots.xdmf
// must be readable and equal to the same snapshot of an uninterrupted run, bit for bit; the
// finished series (all snapshots, the XDMF index and monitors.csv) must equal the uninterrupted
// run's exactly, at the same thread count.
#include <gtest/gtest.h>

#include <poll.h>
#include <sys/inotify.h>

#include <chrono>
#include <cstdlib>
#include <functional>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>

#include "helpers.hpp"
#include "sph/run.hpp"
#include "sph/snapshot.hpp"

namespace {

namespace fs = std::filesystem;
using rel::Child;

// A 2D dam break small enough to run in about a second: 800 fluid particles, 21 snapshots,
// monitors every half snapshot interval with a front position, a pressure probe and a gauge.
const char *case_text = R"([scene]
name = "kill_resume"
dimension = 2
[fluid]
density = 1000.0
gravity = [0.0, -9.81]
expected_depth = 0.4
[geometry]
dx = 0.01
[geometry.tank]
min = [0.0, 0.0]
max = [0.8, 0.6]
slip = "no-slip"
[[geometry.fluid]]
min = [0.0, 0.0]
max = [0.2, 0.4]
[numerics]
h_over_dx = 1.3
integrator = "rk4"
t_end = 0.2
[output]
snapshot_interval = 0.01
monitor_interval = 0.005
front_position = true
[[output.pressure_probe]]
name = "P1"
position = [0.8, 0.05]
[[output.wave_gauge]]
name = "H1"
position = [0.3]
)";
constexpr int last_snapshot = 20; // t_end / snapshot_interval
const std::string threads = "2";

/// Directory events (file created, renamed into place) through inotify.
class Watch {
public:
  explicit Watch(const fs::path &dir) {
    fd_ = inotify_init1(IN_CLOEXEC);
    wd_ = inotify_add_watch(fd_, dir.c_str(), IN_CREATE | IN_MOVED_TO);
    if (fd_ < 0 || wd_ < 0)
      ADD_FAILURE() << "inotify on " << dir << " failed: " << std::strerror(errno);
  }
  ~Watch() {
    if (fd_ >= 0)
      ::close(fd_);
  }
  /// Waits until an event with `mask` bits names `file`; false if the child exited first or
  /// after `timeout_s` seconds.
  bool wait_for(std::uint32_t mask, const std::string &file, Child &child, double timeout_s = 60) {
    const auto t0 = std::chrono::steady_clock::now();
    alignas(inotify_event) char buf[8192];
    while (true) {
      pollfd p{fd_, POLLIN, 0};
      const int r = ::poll(&p, 1, 20);
      if (r > 0) {
        const ssize_t len = ::read(fd_, buf, sizeof buf);
        for (ssize_t off = 0; off < len;) {
          const auto *e = reinterpret_cast<const inotify_event *>(buf + off);
          if ((e->mask & mask) && e->len > 0 && file == e->name)
            return true;
          off += static_cast<ssize_t>(sizeof(inotify_event) + e->len);
        }
        continue;
      }
      if (!child.running())
        return false;
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > timeout_s)
        return false;
    }
  }

private:
  int fd_ = -1, wd_ = -1;
};

std::vector<std::string> lines_of(const std::string &text, bool complete_only) {
  std::vector<std::string> out;
  std::size_t at = 0;
  while (at < text.size()) {
    const std::size_t nl = text.find('\n', at);
    if (nl == std::string::npos) {
      if (!complete_only)
        out.push_back(text.substr(at));
      break;
    }
    out.push_back(text.substr(at, nl - at));
    at = nl + 1;
  }
  return out;
}

/// Checks the run folder after a kill against the uninterrupted run `ref`; returns the index of
/// the last snapshot with its final name (-1 if none).
int check_after_kill(const fs::path &run, const fs::path &ref, const std::string &moment) {
  SCOPED_TRACE("after the kill " + moment);
  const std::regex snap_re("snap_([0-9]{6})\\.h5");
  std::set<std::string> whole;
  int latest = -1;
  for (const auto &e : fs::directory_iterator(run)) {
    const std::string n = e.path().filename().string();
    std::smatch m;
    if (!std::regex_match(n, m, snap_re))
      continue;
    whole.insert(n);
    latest = std::max(latest, std::stoi(m[1]));
    // Readable, whole, and the same bits as the uninterrupted run's snapshot of that index.
    EXPECT_TRUE(rel::same_snapshot<2>(e.path(), ref / n));
  }
  // Every snapshot the index reports exists under its final name, with the reported time.
  if (fs::exists(run / "snapshots.xdmf")) {
    const std::string x = rel::slurp(run / "snapshots.xdmf");
    EXPECT_TRUE(x.size() > 8 && x.ends_with("</Xdmf>\n")) << "snapshots.xdmf is not whole";
    const std::regex entry_re("<Time Value=\"([^\"]+)\"/>[^]*?>(snap_[0-9]{6}\\.h5):/particles/"
                              "position<");
    int entries = 0;
    for (auto it = std::sregex_iterator(x.begin(), x.end(), entry_re); it != std::sregex_iterator();
         ++it) {
      ++entries;
      const std::string f = (*it)[2];
      EXPECT_TRUE(whole.count(f)) << "snapshots.xdmf lists " << f << ", which is not on disk";
      if (whole.count(f)) {
        EXPECT_EQ(sph::read_snapshot_meta(run / f).time, std::strtod((*it)[1].str().c_str(), 0))
            << f;
      }
    }
    EXPECT_GT(entries, 0);
  }
  // monitors.csv: its complete rows are the uninterrupted run's first rows.
  if (fs::exists(run / "monitors.csv")) {
    const auto got = lines_of(rel::slurp(run / "monitors.csv"), true);
    const auto want = lines_of(rel::slurp(ref / "monitors.csv"), true);
    EXPECT_LE(got.size(), want.size());
    for (std::size_t i = 0; i < std::min(got.size(), want.size()); ++i)
      EXPECT_EQ(got[i], want[i]) << "monitors.csv row " << i;
  }
  return latest;
}

/// One kill: what the run waits for before the SIGKILL.
struct Moment {
  std::string name;
  std::function<bool(Watch &, Child &)> wait; // false: the moment never came
};

/// The case in tmp, kcs-prep into tmp/ref and tmp/run, and the uninterrupted run in tmp/ref.
struct Runs {
  fs::path case_file, ref, run;
};
void prepare(const rel::TempDir &tmp, Runs &r) {
  r = {tmp / "case.toml", tmp / "ref", tmp / "run"};
  rel::spit(r.case_file, case_text);
  for (const auto &dir : {r.ref, r.run}) {
    const auto prep = rel::run_tool("kcs-prep", {r.case_file.string(), "--out", dir.string()},
                                    tmp.path(), "prep_" + dir.filename().string());
    ASSERT_EQ(prep.code, 0) << prep.err;
  }
  const auto one = rel::run_tool(
      "sph-run", {r.case_file.string(), "--out", r.ref.string(), "--threads", threads, "--quiet"},
      tmp.path(), "ref");
  ASSERT_EQ(one.code, 0) << one.err;
  ASSERT_TRUE(fs::exists(r.ref / sph::snapshot_name(last_snapshot)));
}

TEST(KillResume, EveryReportedSnapshotIsWholeAndResumeIsBitwise) {
  rel::TempDir tmp;
  Runs r;
  ASSERT_NO_FATAL_FAILURE(prepare(tmp, r));
  const fs::path &case_file = r.case_file, &ref = r.ref, &run = r.run;

  auto created = [](std::string f) {
    return [f](Watch &w, Child &c) { return w.wait_for(IN_CREATE, f, c); };
  };
  auto renamed = [](std::string f) {
    return [f](Watch &w, Child &c) { return w.wait_for(IN_MOVED_TO, f, c); };
  };
  const std::vector<Moment> moments{
      {"while snapshot 3 is written", created("snap_000003.h5.tmp")},
      {"between snapshot 6 and its index entry",
       [&](Watch &w, Child &c) {
         return renamed("snap_000006.h5")(w, c) && created("snapshots.xdmf.tmp")(w, c);
       }},
      {"inside a step after snapshot 9",
       [&](Watch &w, Child &c) {
         if (!renamed("snap_000009.h5")(w, c))
           return false;
         std::this_thread::sleep_for(std::chrono::milliseconds(3));
         return true;
       }},
      {"while the resumed run rewrites monitors.csv", created("monitors.csv.tmp")},
      {"while snapshot 13 is written", created("snap_000013.h5.tmp")},
      {"right after snapshot 16 is renamed into place", renamed("snap_000016.h5")},
  };

  int mid_write = 0; // kills that left a snapshot's temporary file behind
  int latest = -1;
  for (std::size_t k = 0; k < moments.size(); ++k) {
    SCOPED_TRACE("kill " + std::to_string(k) + " " + moments[k].name);
    std::vector<std::string> args{case_file.string(), "--out", run.string(),
                                  "--threads",        threads, "--quiet"};
    if (k > 0) {
      args.push_back("--resume");
      args.push_back("latest");
    }
    Watch watch(run);
    Child child(rel::tool("sph-run"), args, tmp.path(), "run" + std::to_string(k));
    const bool came = moments[k].wait(watch, child);
    child.kill9();
    ASSERT_TRUE(came) << "the moment never came; sph-run: " << child.err();
    ASSERT_TRUE(child.killed_by_sigkill()) << "sph-run ended before the kill: " << child.err();
    if (k > 0) { // the resumed run announced the snapshot it continues from (flushed at once)
      EXPECT_NE(child.out().find("input " + (run / sph::snapshot_name(latest)).string()),
                std::string::npos)
          << child.out();
    }
    for (const auto &e : fs::directory_iterator(run)) {
      const std::string n = e.path().filename().string();
      if (n.starts_with("snap_") && n.ends_with(".h5.tmp") &&
          !fs::exists(run / n.substr(0, n.size() - 4)))
        ++mid_write;
    }
    const int now = check_after_kill(run, ref, moments[k].name);
    EXPECT_GE(now, latest) << "a whole snapshot disappeared";
    latest = now;
    ASSERT_GE(latest, 0);
  }
  // The snapshot writer was caught between creating its temporary file and the rename.
  EXPECT_GE(mid_write, 1) << "no kill landed while a snapshot was being written";
  std::printf("[          ] kills: %zu, of which %d while a snapshot was being written; "
              "last whole snapshot before the final resume: %d\n",
              moments.size(), mid_write, latest);

  // The final resume reaches t_end.
  const auto fin = rel::run_tool("sph-run",
                                 {case_file.string(), "--out", run.string(), "--threads", threads,
                                  "--quiet", "--resume", "latest"},
                                 tmp.path(), "final");
  ASSERT_EQ(fin.code, 0) << fin.err;
  EXPECT_NE(fin.out.find("input " + (run / sph::snapshot_name(latest)).string()), std::string::npos)
      << fin.out;
  EXPECT_NE(fin.out.find("done: t = 0.2 s"), std::string::npos) << fin.out;

  // The whole series equals the uninterrupted run: every field of every snapshot, the index and
  // the monitor log, and no temporary file is left.
  for (int k = 0; k <= last_snapshot; ++k)
    EXPECT_TRUE(rel::same_snapshot<2>(run / sph::snapshot_name(k), ref / sph::snapshot_name(k)))
        << "snapshot " << k;
  EXPECT_EQ(rel::slurp(run / "snapshots.xdmf"), rel::slurp(ref / "snapshots.xdmf"));
  EXPECT_EQ(rel::slurp(run / "monitors.csv"), rel::slurp(ref / "monitors.csv"));
  // The cost log: one row per snapshot, in order, with the uninterrupted run's time, step and
  // particle count, and the series' wall and CPU time never decreasing across the resumes.
  const auto log = lines_of(rel::slurp(run / "run_log.csv"), true);
  const auto log_ref = lines_of(rel::slurp(ref / "run_log.csv"), true);
  ASSERT_EQ(log.size(), std::size_t(last_snapshot) + 2) << rel::slurp(run / "run_log.csv");
  ASSERT_EQ(log_ref.size(), log.size());
  EXPECT_EQ(log[0], "snapshot,time,step,particles,threads,wall_s,cpu_s");
  double wall_prev = 0, cpu_prev = 0;
  for (std::size_t i = 1; i < log.size(); ++i) {
    const auto row = sph::parse_run_log_row(log[i]), row_ref = sph::parse_run_log_row(log_ref[i]);
    ASSERT_TRUE(row.has_value()) << log[i];
    ASSERT_TRUE(row_ref.has_value()) << log_ref[i];
    EXPECT_EQ(row->snapshot, static_cast<std::int64_t>(i) - 1);
    EXPECT_EQ(row->snapshot, row_ref->snapshot);
    EXPECT_EQ(row->time, row_ref->time);
    EXPECT_EQ(row->step, row_ref->step);
    EXPECT_EQ(row->particles, row_ref->particles);
    EXPECT_GE(row->wall_s, wall_prev) << log[i];
    EXPECT_GE(row->cpu_s, cpu_prev) << log[i];
    wall_prev = row->wall_s;
    cpu_prev = row->cpu_s;
  }
  for (const auto &e : fs::directory_iterator(run))
    EXPECT_FALSE(e.path().extension() == ".tmp") << "left behind: " << e.path();
}

/// sph-run --t-end: a run stopped early at T, then resumed to the case's t_end, is the
/// uninterrupted run bit for bit; a bad T is refused before anything is written.
TEST(KillResume, TEndStopsEarlyAndAResumeGoesOnBitwise) {
  rel::TempDir tmp;
  Runs r;
  ASSERT_NO_FATAL_FAILURE(prepare(tmp, r));
  const fs::path &case_file = r.case_file, &ref = r.ref, &run = r.run;
  for (const std::string bad : {"0", "-0.1", "abc", "0.1s", "inf", ""}) {
    const auto res = rel::run_tool(
        "sph-run", {case_file.string(), "--out", run.string(), "--t-end", bad}, tmp.path(), "bad");
    EXPECT_EQ(res.code, 2) << "--t-end '" << bad << "': " << res.err;
    EXPECT_NE(res.err.find("--t-end"), std::string::npos) << res.err;
  }
  EXPECT_FALSE(fs::exists(run / sph::snapshot_name(0))) << "a refused run wrote a snapshot";

  auto sph_run = [&](std::vector<std::string> extra, const std::string &tag) {
    std::vector<std::string> args{case_file.string(), "--out", run.string(),
                                  "--threads",        threads, "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    return rel::run_tool("sph-run", args, tmp.path(), tag);
  };
  const auto part = sph_run({"--t-end", "0.1"}, "part");
  ASSERT_EQ(part.code, 0) << part.err;
  EXPECT_NE(part.out.find("done: t = 0.1 s"), std::string::npos) << part.out;
  EXPECT_TRUE(fs::exists(run / sph::snapshot_name(last_snapshot / 2)));
  EXPECT_FALSE(fs::exists(run / sph::snapshot_name(last_snapshot / 2 + 1)));
  const auto rest = sph_run({"--resume", "latest"}, "rest");
  ASSERT_EQ(rest.code, 0) << rest.err;
  EXPECT_NE(rest.out.find("done: t = 0.2 s"), std::string::npos) << rest.out;
  for (int k = 0; k <= last_snapshot; ++k)
    EXPECT_TRUE(rel::same_snapshot<2>(run / sph::snapshot_name(k), ref / sph::snapshot_name(k)))
        << "snapshot " << k;
  EXPECT_EQ(rel::slurp(run / "monitors.csv"), rel::slurp(ref / "monitors.csv"));
}

// An earlier, longer run's snapshots are not part of a new series: sph-post reads every
// snap_*.h5 in the folder. A fresh run is refused over them unless told --overwrite, and then
// removes them (and a stale last_good.h5); a run resumed from an earlier snapshot removes the
// ones after it, and a refused run removes nothing.
TEST(KillResume, SnapshotsPastWhereARunStartsAreRemovedOnceItsInputIsGood) {
  rel::TempDir tmp;
  Runs r;
  ASSERT_NO_FATAL_FAILURE(prepare(tmp, r));
  const fs::path &case_file = r.case_file, &ref = r.ref, &run = r.run;
  auto sph_run = [&](std::vector<std::string> extra, const std::string &tag) {
    std::vector<std::string> args{case_file.string(), "--out", run.string(),
                                  "--threads",        threads, "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    return rel::run_tool("sph-run", args, tmp.path(), tag);
  };
  auto snapshots_on_disk = [&] {
    int n = 0, last = -1;
    for (int k = 0; k <= last_snapshot + 5; ++k)
      if (fs::exists(run / sph::snapshot_name(k)))
        ++n, last = k;
    return std::pair{n, last};
  };
  ASSERT_EQ(sph_run({}, "full").code, 0);
  ASSERT_EQ(snapshots_on_disk(), (std::pair{last_snapshot + 1, last_snapshot}));

  // Refused (the particles file is cut short): the series stays whole.
  const std::string particles = rel::slurp(run / "particles.h5");
  rel::spit(run / "particles.h5", particles.substr(0, particles.size() / 2));
  const auto refused = sph_run({}, "refused");
  EXPECT_NE(refused.code, 0);
  EXPECT_EQ(snapshots_on_disk(), (std::pair{last_snapshot + 1, last_snapshot}));
  rel::spit(run / "particles.h5", particles);

  // Resumed from snapshot 5 to t = 0.1 s: 6 to 20 go, and a last_good.h5 of the branch given up
  // (t = 0.15 s); 6 to 10 come back with the same bits.
  fs::copy_file(run / sph::snapshot_name(15), run / "last_good.h5");
  const auto mid =
      sph_run({"--resume", (run / sph::snapshot_name(5)).string(), "--t-end", "0.1"}, "mid");
  ASSERT_EQ(mid.code, 0) << mid.err;
  EXPECT_FALSE(fs::exists(run / "last_good.h5"));
  EXPECT_NE(mid.out.find("removed 15 snapshots (snap_000006.h5 to snap_000020.h5) and "
                         "last_good.h5"),
            std::string::npos)
      << mid.out;
  EXPECT_EQ(snapshots_on_disk(), (std::pair{last_snapshot / 2 + 1, last_snapshot / 2}));
  for (int k = 0; k <= last_snapshot / 2; ++k)
    EXPECT_TRUE(rel::same_snapshot<2>(run / sph::snapshot_name(k), ref / sph::snapshot_name(k)))
        << "snapshot " << k;

  // A fresh run into the folder without --overwrite is refused before it writes anything: the
  // earlier series (here to t = 0.1 s) is the user's to go on with or give up. The message says
  // how.
  fs::copy_file(run / sph::snapshot_name(3), run / "last_good.h5");
  rel::spit(run / "snap_000011.h5.tmp", "a write cut short by a kill");
  rel::spit(run / "run_log.csv.tmp", "a log rewrite cut short by a kill");
  rel::spit(run / "notes.txt.tmp", "not sph-run's: it stays"); // only sph-run's own names go
  const std::string monitors = rel::slurp(run / "monitors.csv"),
                    costs = rel::slurp(run / "run_log.csv");
  const auto kept = sph_run({"--t-end", "0.05"}, "kept");
  EXPECT_EQ(kept.code, 1);
  EXPECT_NE(kept.err.find(run.string() + " holds 11 snapshots of an earlier run (snap_000000.h5 "
                                         "to snap_000010.h5, to t = 0.1 s): a fresh run "
                                         "would remove them. Continue that run with --resume "
                                         "latest, or start a new series with --overwrite"),
            std::string::npos)
      << kept.err;
  EXPECT_EQ(snapshots_on_disk(), (std::pair{last_snapshot / 2 + 1, last_snapshot / 2}));
  EXPECT_TRUE(fs::exists(run / "last_good.h5"));
  EXPECT_TRUE(fs::exists(run / "snap_000011.h5.tmp"));
  EXPECT_EQ(rel::slurp(run / "monitors.csv"), monitors);
  EXPECT_EQ(rel::slurp(run / "run_log.csv"), costs);
  const auto both = sph_run({"--overwrite", "--resume", "latest"}, "both");
  EXPECT_EQ(both.code, 2);
  EXPECT_NE(both.err.find("--overwrite and --resume do not go together"), std::string::npos)
      << both.err;

  // With --overwrite, a fresh run to t = 0.05 s: snapshots 6 to 10, the stale last_good.h5 and
  // the killed write's leftover go.
  const auto fresh = sph_run({"--overwrite", "--t-end", "0.05"}, "fresh");
  ASSERT_EQ(fresh.code, 0) << fresh.err;
  EXPECT_NE(fresh.out.find("removed 11 snapshots (snap_000000.h5 to snap_000010.h5) and "
                           "last_good.h5"),
            std::string::npos)
      << fresh.out;
  EXPECT_EQ(snapshots_on_disk(), (std::pair{6, 5}));
  EXPECT_FALSE(fs::exists(run / "last_good.h5"));
  EXPECT_FALSE(fs::exists(run / "snap_000011.h5.tmp"));
  EXPECT_FALSE(fs::exists(run / "run_log.csv.tmp"));
  EXPECT_EQ(rel::slurp(run / "notes.txt.tmp"), "not sph-run's: it stays");
  fs::remove(run / "notes.txt.tmp");
  for (int k = 0; k <= 5; ++k)
    EXPECT_TRUE(rel::same_snapshot<2>(run / sph::snapshot_name(k), ref / sph::snapshot_name(k)))
        << "snapshot " << k;
  const std::string x = rel::slurp(run / "snapshots.xdmf");
  EXPECT_EQ(x.find(sph::snapshot_name(6)), std::string::npos) << "the index lists a removed file";

  // A resume that takes no step (to its own time) still leaves an index of what is there; a
  // last_good.h5 from before the snapshot resumed from stays.
  fs::copy_file(run / sph::snapshot_name(1), run / "last_good.h5");
  const auto none =
      sph_run({"--resume", (run / sph::snapshot_name(2)).string(), "--t-end", "0.02"}, "none");
  ASSERT_EQ(none.code, 0) << none.err;
  EXPECT_EQ(snapshots_on_disk(), (std::pair{3, 2}));
  const std::string x2 = rel::slurp(run / "snapshots.xdmf");
  EXPECT_NE(x2.find(sph::snapshot_name(2)), std::string::npos);
  EXPECT_EQ(x2.find(sph::snapshot_name(3)), std::string::npos) << "the index lists a removed file";
  EXPECT_TRUE(fs::exists(run / "last_good.h5"));
  fs::remove(run / "last_good.h5");

  // Stopped between two snapshot times (t = 0.105 s), the end state is snapshot 11; a resume
  // from it writes snapshot 11 again at t = 0.11 s and goes on (its steps after 0.105 s are not
  // the uninterrupted run's, which did not stop there).
  ASSERT_EQ(sph_run({"--overwrite", "--t-end", "0.105"}, "between").code, 0);
  ASSERT_EQ(snapshots_on_disk(), (std::pair{12, 11}));
  const auto on = sph_run({"--resume", "latest"}, "on");
  ASSERT_EQ(on.code, 0) << on.err;
  EXPECT_EQ(snapshots_on_disk(), (std::pair{last_snapshot + 1, last_snapshot}));
  for (int k = 0; k <= last_snapshot; ++k) {
    if (k <= 10) {
      EXPECT_TRUE(rel::same_snapshot<2>(run / sph::snapshot_name(k), ref / sph::snapshot_name(k)))
          << "snapshot " << k;
    }
    EXPECT_NEAR(sph::read_snapshot_meta(run / sph::snapshot_name(k)).time, 0.01 * k, 1e-12) << k;
  }

  // The case's snapshot interval changed since the series was written: snapshot 5 (t = 0.05 s)
  // would be number 3 of the new numbering. Refused, and nothing removed.
  const fs::path other = tmp / "other_interval.toml";
  std::string text = case_text;
  text.replace(text.find("snapshot_interval = 0.01"), 24, "snapshot_interval = 0.02");
  rel::spit(other, text);
  const auto changed = rel::run_tool("sph-run",
                                     {other.string(), "--out", run.string(), "--resume",
                                      (run / sph::snapshot_name(5)).string(), "--quiet"},
                                     tmp.path(), "changed");
  EXPECT_EQ(changed.code, 1);
  EXPECT_NE(changed.err.find("snap_000005.h5': resumed from snapshot 5, but at its time the "
                             "case's output.snapshot_interval numbers the next one 3"),
            std::string::npos)
      << changed.err;
  EXPECT_EQ(snapshots_on_disk(), (std::pair{last_snapshot + 1, last_snapshot}));
}

} // namespace
