// Time-delay estimation, the paper's section 5 experiment: the sensor is
// moved across a straight seam with a slow sine (1 Hz); the robot's measured
// lateral position r(t) (from the joints, robot clock, every 4 ms) and the
// sensor's measured seam offset y_i (p_S.y, one per result) are
// cross-correlated; the lag of the correlation peak, refined below the
// sample spacing by a parabola through the three samples around the peak, is
// the delay.
//
//   fixed-delay mode: sensor times t_i = t_send,i        -> lag = DeltaT
//   per-frame mode:   sensor times t_i = t_send,i + (t_seam - t_rx)_i
//                                                         -> lag = d_net
// (same data, two time axes; both on the robot clock, since t_seam - t_rx is
// a difference of sensor-clock times).
//
// Correlation at lag L: the normalised (Pearson) correlation of y_i with
// r(t_i + L), r linearly interpolated between its samples, over the samples
// whose t_i + L lies inside the robot series. Its magnitude is maximised
// (the sensor sees the seam move opposite to the sensor: the sign is
// reported, not assumed).
//
// Units: ns, and any unit of length (the correlation is normalised). Pure
// functions: no threads, clocks or I/O except the CSV readers, which throw
// std::runtime_error naming the file and line.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include "seamtrack/core/time.hpp"

namespace seamtrack::calib {

struct TimeSeries {
  std::vector<Nanos> t_ns;  // increasing (robot series); any order is fine for the sensor series
  std::vector<double> value;
  std::size_t size() const { return t_ns.size(); }
};

struct DelayOptions {
  Nanos min_lag_ns = 0;
  Nanos max_lag_ns = 20 * kNanosPerMilli;
  Nanos lag_step_ns = 0;  // 0: the robot series' median sample spacing
  std::size_t min_samples = 50;
};

struct DelayEstimate {
  bool ok = false;
  std::string error;              // why not, when !ok
  double delay_ns = 0.0;          // sub-sample lag of the peak
  double peak_correlation = 0.0;  // signed, at the grid peak (-1..1)
  double sign = 0.0;              // +1: sensor follows r, -1: sensor mirrors r
  std::size_t samples = 0;        // sensor samples used at the peak
  Nanos lag_step_ns = 0;
};

DelayEstimate estimate_delay(const TimeSeries& robot, const TimeSeries& sensor,
                             const DelayOptions& options = {});

// The correlation at one lag (exposed for tests and plots); NaN when fewer
// than 3 samples overlap.
double correlation_at(const TimeSeries& robot, const TimeSeries& sensor, double lag_ns,
                      std::size_t* used = nullptr);

// Recorded data (seamtrack calib delay; the format is in robot/README.md):
//   robot CSV:  header "t_ns,lateral_mm", then one joint sample per line
//               (robot clock, lateral sensor position across the seam);
//   sensor CSV: header "t_send_ns,seam_offset_ns,y_mm", one result per line
//               (t_send echoed, t_seam - t_rx, p_S.y).
struct DelayRecording {
  TimeSeries robot;
  std::vector<Nanos> t_send_ns;
  std::vector<Nanos> seam_offset_ns;
  std::vector<double> y_mm;
};
DelayRecording read_delay_csv(const std::filesystem::path& robot_csv,
                              const std::filesystem::path& sensor_csv);
void write_delay_csv(const DelayRecording& rec, const std::filesystem::path& robot_csv,
                     const std::filesystem::path& sensor_csv);

struct DelayCalibration {
  DelayEstimate delta_T;  // fixed-delay mode
  DelayEstimate d_net;    // per-frame mode
};
DelayCalibration calibrate_delays(const DelayRecording& rec, const DelayOptions& options = {});

}  // namespace seamtrack::calib
