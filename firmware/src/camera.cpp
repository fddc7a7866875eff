#include "seamtrack/firmware/camera.hpp"

#include <time.h>

#include <cerrno>

#include "seamtrack/net/udp.hpp"

namespace seamtrack::firmware {

SimTiming::SimTiming(const TimingModel& model) : model_(model), rng_(model.seed) {}

Nanos SimTiming::start(Nanos t_rx_ns, Nanos exposure_ns) {
  const Nanos t0 = model_.pace == Pace::kVirtual ? t_rx_ns : net::clock_now_ns(CLOCK_MONOTONIC);
  if (model_.zero_readout) return t0;
  Nanos jitter = 0;
  if (model_.start_jitter_ns > 0) {
    jitter = static_cast<Nanos>(rng_() % static_cast<std::uint64_t>(model_.start_jitter_ns));
  }
  return t0 + model_.start_latency_ns + jitter + exposure_ns / 2;
}

Nanos SimTiming::readout_end(Nanos t_start_ns, const Roi& roi) const {
  if (model_.zero_readout) return t_start_ns;
  return t_start_ns + model_.readout.readout_ns(roi);
}

void SimTiming::sleep_until(Nanos t_ns) const {
  if (model_.pace == Pace::kVirtual) return;
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / kNanosPerSecond);
  ts.tv_nsec = static_cast<long>(t_ns % kNanosPerSecond);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

std::string check_roi(const Roi& roi, const CameraInfo& info) {
  if (roi.x < 0 || roi.y < 0 || roi.width <= 0 || roi.height <= 0) {
    return "roi: x, y must be >= 0 and width, height > 0";
  }
  if (roi.x + roi.width > info.image.width) {
    return "roi: x + width = " + std::to_string(roi.x + roi.width) + " > image width " +
           std::to_string(info.image.width);
  }
  if (roi.y + roi.height > info.image.height) {
    return "roi: y + height = " + std::to_string(roi.y + roi.height) + " > image height " +
           std::to_string(info.image.height);
  }
  if (roi.width < info.min_roi_width || roi.height < info.min_roi_height) {
    return "roi: at least " + std::to_string(info.min_roi_width) + " x " +
           std::to_string(info.min_roi_height) + " px";
  }
  return {};
}

}  // namespace seamtrack::firmware
