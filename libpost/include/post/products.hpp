// sph-post's products of the paper's Section 4, made from a series of sph-run snapshots.
//
// Every product is written in the product frame of [post] (sph::PostSpec):
//   x_p = x_direction (x - x_fp), y_p = y - y_centreplane, z_p = z - water_level
// (2D: x_p and z_p, z the second coordinate), stated in each file (VTK field data "frame",
// CSV header lines starting with '#'). Files go to a staging folder first and are renamed into
// place only when every product is complete, so a failed run overwrites nothing.
#pragma once

#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sph/case.hpp"

namespace post {

class PostError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

struct Products {
  bool particles = false, free_surface = false, gauges = false, mean_map = false, slices = false,
       hull_profile = false, breaking = false, forces = false;
  bool any() const {
    return particles || free_surface || gauges || mean_map || slices || hull_profile || breaking ||
           forces;
  }
};

/// The switches of [post].
Products products_from_case(const sph::PostSpec &p);
/// "all" or a comma list of particles, free_surface, gauges, mean_map, slices, hull_profile,
/// breaking, forces;
/// throws PostError naming an unknown product.
Products parse_products(const std::string &list);

/// Whether time t lies in the mean window [mean_map_start, mean_map_end] (end 0: no end), the
/// window of every mean product (gauge, hull-profile, force and breaking means, the mean map).
bool in_mean_window(const sph::PostSpec &p, double t);
/// sph-post's --window: "T0,T1" in seconds (T1 "end": to the last snapshot) replaces [post]
/// mean_map_start and mean_map_end; throws PostError quoting the text when it is not that.
void apply_window(const std::string &text, sph::PostSpec &p);
/// Throws PostError naming `run_dir`, the window and the series' time span when no snapshot of
/// the folder lies in the mean window (an empty folder is left to make_products).
void check_window(const sph::PostSpec &p, const std::filesystem::path &run_dir);

/// A gauge in the product frame (x_p[, y_p]).
struct GaugePoint {
  std::string name, group;
  double x = 0, y = 0;
  bool table2 = false; // from the built-in Table 2 list: dropped (with a warning) when outside
                       // the domain, where a listed [[post.gauge]] is an error
};
/// The 15 wave gauges of the paper's Table 2 (KCS; x from the FP towards the stern, y from the
/// centreplane, metres), grouped by x station ("x0.000", ...).
std::vector<GaugePoint> kcs_table2();
/// Table 2 (if kcs_table2) followed by the [[post.gauge]] list.
std::vector<GaugePoint> gauge_list(const sph::PostSpec &p);

struct PostReport {
  std::size_t snapshots = 0;
  std::vector<std::filesystem::path> files;            // written, relative to the post folder
  std::vector<std::pair<std::string, double>> seconds; // wall time per stage
};

/// Reads every snapshot of `run_dir` and writes the series summary (series_summary.csv) and the
/// requested products into `post_dir`. Throws PostError / sph::SnapshotError naming the file,
/// gauge or key at fault; nothing in `post_dir` is changed then.
PostReport make_products(const sph::Case &c, const std::filesystem::path &run_dir,
                         const std::filesystem::path &post_dir, const Products &what,
                         const std::function<void(const std::string &)> &log = {});

} // namespace post
