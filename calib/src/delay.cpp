// Cross-correlation delay estimation with sub-sample peak interpolation
// (see delay.hpp).
#include "seamtrack/calib/delay.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace seamtrack::calib {

namespace {

// r(t) by linear interpolation; false outside the series.
bool sample(const TimeSeries& r, double t, double* out) {
  if (r.t_ns.empty() || t < static_cast<double>(r.t_ns.front()) ||
      t > static_cast<double>(r.t_ns.back())) {
    return false;
  }
  const auto it = std::upper_bound(r.t_ns.begin(), r.t_ns.end(), static_cast<Nanos>(std::floor(t)));
  std::size_t hi = static_cast<std::size_t>(it - r.t_ns.begin());
  if (hi >= r.t_ns.size()) hi = r.t_ns.size() - 1;
  const std::size_t lo = hi == 0 ? 0 : hi - 1;
  const double ta = static_cast<double>(r.t_ns[lo]), tb = static_cast<double>(r.t_ns[hi]);
  if (tb <= ta) {
    *out = r.value[lo];
    return true;
  }
  const double w = (t - ta) / (tb - ta);
  *out = (1.0 - w) * r.value[lo] + w * r.value[hi];
  return true;
}

std::string validate(const TimeSeries& robot, const TimeSeries& sensor) {
  if (robot.t_ns.size() != robot.value.size())
    return "robot series: times and values differ in length";
  if (sensor.t_ns.size() != sensor.value.size())
    return "sensor series: times and values differ in length";
  if (robot.size() < 3) return "robot series: fewer than 3 samples";
  for (std::size_t i = 1; i < robot.size(); ++i) {
    if (robot.t_ns[i] <= robot.t_ns[i - 1])
      return "robot series: times not increasing at sample " + std::to_string(i);
  }
  for (double v : robot.value) {
    if (!std::isfinite(v)) return "robot series: non-finite value";
  }
  for (double v : sensor.value) {
    if (!std::isfinite(v)) return "sensor series: non-finite value";
  }
  return {};
}

}  // namespace

double correlation_at(const TimeSeries& robot, const TimeSeries& sensor, double lag_ns,
                      std::size_t* used) {
  double sy = 0, sr = 0, syy = 0, srr = 0, syr = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < sensor.size(); ++i) {
    double r;
    if (!sample(robot, static_cast<double>(sensor.t_ns[i]) + lag_ns, &r)) continue;
    const double y = sensor.value[i];
    sy += y;
    sr += r;
    syy += y * y;
    srr += r * r;
    syr += y * r;
    ++n;
  }
  if (used != nullptr) *used = n;
  if (n < 3) return std::numeric_limits<double>::quiet_NaN();
  const double dn = static_cast<double>(n);
  const double cov = syr - sy * sr / dn;
  const double vy = syy - sy * sy / dn, vr = srr - sr * sr / dn;
  if (vy <= 0.0 || vr <= 0.0) return std::numeric_limits<double>::quiet_NaN();
  return cov / std::sqrt(vy * vr);
}

DelayEstimate estimate_delay(const TimeSeries& robot, const TimeSeries& sensor,
                             const DelayOptions& o) {
  DelayEstimate est;
  est.error = validate(robot, sensor);
  if (!est.error.empty()) return est;
  if (o.max_lag_ns <= o.min_lag_ns) {
    est.error = "max_lag_ns must be greater than min_lag_ns";
    return est;
  }
  Nanos step = o.lag_step_ns;
  if (step <= 0) {
    std::vector<Nanos> d(robot.size() - 1);
    for (std::size_t i = 1; i < robot.size(); ++i) d[i - 1] = robot.t_ns[i] - robot.t_ns[i - 1];
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
    step = d[d.size() / 2];
  }
  est.lag_step_ns = step;
  // Grid from one step below the range to one above, so the parabola has neighbours at the edges.
  std::vector<double> lags, corr;
  for (Nanos lag = o.min_lag_ns - step; lag <= o.max_lag_ns + step; lag += step) {
    lags.push_back(static_cast<double>(lag));
    corr.push_back(correlation_at(robot, sensor, static_cast<double>(lag)));
  }
  std::size_t best = 0;
  double best_abs = -1.0;
  for (std::size_t i = 1; i + 1 < corr.size(); ++i) {
    if (std::isfinite(corr[i]) && std::abs(corr[i]) > best_abs) {
      best_abs = std::abs(corr[i]);
      best = i;
    }
  }
  if (best_abs < 0.0) {
    est.error =
        "the two series do not overlap at any lag in the range (is the sensor CSV on the robot "
        "clock?)";
    return est;
  }
  correlation_at(robot, sensor, lags[best], &est.samples);
  if (est.samples < o.min_samples) {
    est.error = "only " + std::to_string(est.samples) +
                " sensor samples overlap the robot series (need " + std::to_string(o.min_samples) +
                ")";
    return est;
  }
  est.sign = corr[best] >= 0.0 ? 1.0 : -1.0;
  est.peak_correlation = corr[best];
  const double cm = est.sign * corr[best - 1], c0 = est.sign * corr[best],
               cp = est.sign * corr[best + 1];
  if (!std::isfinite(cm) || !std::isfinite(cp)) {
    est.error = "the correlation peak lies at the edge of the data";
    return est;
  }
  const double denom = cm - 2.0 * c0 + cp;
  double delta = 0.0;  // in steps, from the grid peak
  if (denom < 0.0) delta = std::clamp(0.5 * (cm - cp) / denom, -0.5, 0.5);
  est.delay_ns = lags[best] + delta * static_cast<double>(step);
  if (est.delay_ns < static_cast<double>(o.min_lag_ns) - 0.5 * static_cast<double>(step) ||
      est.delay_ns > static_cast<double>(o.max_lag_ns) + 0.5 * static_cast<double>(step)) {
    est.error = "the correlation peak lies outside the lag range (widen --max-lag-ms?)";
    return est;
  }
  est.ok = true;
  return est;
}

DelayCalibration calibrate_delays(const DelayRecording& rec, const DelayOptions& options) {
  DelayCalibration out;
  TimeSeries fixed, per_frame;
  for (std::size_t i = 0; i < rec.t_send_ns.size(); ++i) {
    fixed.t_ns.push_back(rec.t_send_ns[i]);
    fixed.value.push_back(rec.y_mm[i]);
    per_frame.t_ns.push_back(rec.t_send_ns[i] + rec.seam_offset_ns[i]);
    per_frame.value.push_back(rec.y_mm[i]);
  }
  out.delta_T = estimate_delay(rec.robot, fixed, options);
  // d_net is the small remainder once the sensor-measured part is removed.
  DelayOptions net = options;
  net.min_lag_ns = std::min<Nanos>(options.min_lag_ns, -5 * kNanosPerMilli);
  net.max_lag_ns = std::min<Nanos>(options.max_lag_ns, 10 * kNanosPerMilli);
  out.d_net = estimate_delay(rec.robot, per_frame, net);
  return out;
}

// ------------------------------------------------------------------ CSV ---

namespace {

std::vector<std::vector<std::string>> read_csv(const std::filesystem::path& file,
                                               const std::string& header, std::size_t columns) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot be opened");
  std::string line;
  std::size_t line_no = 0;
  bool have_header = false;
  std::vector<std::vector<std::string>> rows;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (!have_header) {
      if (line != header) {
        throw std::runtime_error(file.string() + ":" + std::to_string(line_no) +
                                 ": expected the header '" + header + "', got '" + line + "'");
      }
      have_header = true;
      continue;
    }
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (cells.size() != columns) {
      throw std::runtime_error(file.string() + ":" + std::to_string(line_no) + ": expected " +
                               std::to_string(columns) + " values, got " +
                               std::to_string(cells.size()));
    }
    rows.push_back(cells);
  }
  if (!have_header)
    throw std::runtime_error(file.string() + ": empty (no header '" + header + "')");
  return rows;
}

Nanos parse_ns(const std::string& text, const std::filesystem::path& file, std::size_t row) {
  std::size_t used = 0;
  long long v = 0;
  try {
    v = std::stoll(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty()) {
    throw std::runtime_error(file.string() + ": data row " + std::to_string(row + 1) +
                             ": expected an integer time in ns, got '" + text + "'");
  }
  return static_cast<Nanos>(v);
}

double parse_mm(const std::string& text, const std::filesystem::path& file, std::size_t row) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || text.empty() || !std::isfinite(v)) {
    throw std::runtime_error(file.string() + ": data row " + std::to_string(row + 1) +
                             ": expected a finite number, got '" + text + "'");
  }
  return v;
}

}  // namespace

DelayRecording read_delay_csv(const std::filesystem::path& robot_csv,
                              const std::filesystem::path& sensor_csv) {
  DelayRecording rec;
  const auto r = read_csv(robot_csv, "t_ns,lateral_mm", 2);
  for (std::size_t i = 0; i < r.size(); ++i) {
    rec.robot.t_ns.push_back(parse_ns(r[i][0], robot_csv, i));
    rec.robot.value.push_back(parse_mm(r[i][1], robot_csv, i));
    if (i > 0 && rec.robot.t_ns[i] <= rec.robot.t_ns[i - 1]) {
      throw std::runtime_error(robot_csv.string() + ": data row " + std::to_string(i + 1) +
                               ": t_ns does not increase");
    }
  }
  const auto s = read_csv(sensor_csv, "t_send_ns,seam_offset_ns,y_mm", 3);
  for (std::size_t i = 0; i < s.size(); ++i) {
    rec.t_send_ns.push_back(parse_ns(s[i][0], sensor_csv, i));
    rec.seam_offset_ns.push_back(parse_ns(s[i][1], sensor_csv, i));
    rec.y_mm.push_back(parse_mm(s[i][2], sensor_csv, i));
  }
  return rec;
}

void write_delay_csv(const DelayRecording& rec, const std::filesystem::path& robot_csv,
                     const std::filesystem::path& sensor_csv) {
  std::ofstream r(robot_csv), s(sensor_csv);
  if (!r) throw std::runtime_error(robot_csv.string() + ": cannot be written");
  if (!s) throw std::runtime_error(sensor_csv.string() + ": cannot be written");
  r << "t_ns,lateral_mm\n";
  r.precision(12);
  for (std::size_t i = 0; i < rec.robot.size(); ++i)
    r << rec.robot.t_ns[i] << ',' << rec.robot.value[i] << '\n';
  s << "t_send_ns,seam_offset_ns,y_mm\n";
  s.precision(12);
  for (std::size_t i = 0; i < rec.t_send_ns.size(); ++i) {
    s << rec.t_send_ns[i] << ',' << rec.seam_offset_ns[i] << ',' << rec.y_mm[i] << '\n';
  }
}

}  // namespace seamtrack::calib
