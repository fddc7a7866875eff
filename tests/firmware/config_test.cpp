// seamtrackd's config: every bad value refused naming its key and reason.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

#include "seamtrack/firmware/daemon_config.hpp"
#include "seamtrack/vision/seam_features.hpp"
#include "test_support.hpp"

namespace seamtrack::firmware::test {
namespace {

std::string error_of(const std::string& yaml) {
  try {
    config_from_yaml(yaml);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

constexpr const char* kGood = "network: {port: 50200}\ncamera: {backend: sim}\n";

TEST(DaemonConfig, MinimalConfigHasTheDocumentedDefaults) {
  const DaemonConfig c = config_from_yaml(kGood);
  EXPECT_EQ(c.udp.port, 50200);
  EXPECT_EQ(c.udp.bind_address, "0.0.0.0");
  EXPECT_EQ(c.udp.timestamps, net::TimestampMode::kSoftware);
  EXPECT_EQ(c.realtime.policy, RealtimePolicy::kWarn);
  EXPECT_EQ(c.backend, net::CameraBackend::kSim);
  EXPECT_EQ(c.camera.roi, c.sensor.roi);
  EXPECT_EQ(c.frame_buffers, 4);
  EXPECT_EQ(c.vision.max_gap_mm, vision::SeamParams{}.max_gap_mm);
  EXPECT_EQ(c.vision.tracking.half_width_mm, 1.0);  // tracking on by default
  EXPECT_EQ(c.vision.tracking.max_age_frames, 25);
  EXPECT_FALSE(c.vision.tracking.gap_prior);  // opt-in (firmware/README.md, "Tracking")
  EXPECT_EQ(c.vision.tracking.min_sigma_mm, 0.01);
  const DaemonConfig t = config_from_yaml(std::string(kGood) +
                                          "vision: {tracking: {half_width_mm: 0.6, "
                                          "max_age_frames: 50, gap_prior: true, "
                                          "min_sigma_mm: 0.02}}\n");
  EXPECT_EQ(t.vision.tracking.half_width_mm, 0.6);
  EXPECT_EQ(t.vision.tracking.max_age_frames, 50);
  EXPECT_TRUE(t.vision.tracking.gap_prior);
  EXPECT_EQ(t.vision.tracking.min_sigma_mm, 0.02);
  EXPECT_FALSE(config_from_yaml(std::string(kGood) + "vision: {tracking: {half_width_mm: 0}}\n")
                   .vision.tracking.enabled());
}

TEST(DaemonConfig, ReadsTheJointSpecificationsWidestGap) {
  const DaemonConfig c = config_from_yaml(std::string(kGood) + "vision: {max_gap_mm: 0.45}\n");
  EXPECT_EQ(c.vision.max_gap_mm, 0.45);
}

TEST(DaemonConfig, ExampleDeployConfigIsValidApartFromItsSensorPath) {
  // The shipped example points at the packaged /usr/share/seamtrack/sensor.yaml;
  // everything else in it must parse.
  ConfigNode root =
      ConfigNode::load_file(std::string(SEAMTRACK_SOURCE_DIR) + "/firmware/deploy/seamtrackd.yaml");
  YAML::Node y = YAML::Clone(root.yaml());
  y["sensor_model"] = sensor_yaml_path();
  const DaemonConfig c =
      parse_daemon_config(ConfigNode(y, "seamtrackd.yaml", ""), SEAMTRACK_SOURCE_DIR);
  EXPECT_EQ(c.udp.port, 50200);
  EXPECT_EQ(c.camera.roi, (Roi{0, 112, 512, 32}));
  ASSERT_EQ(c.presets.size(), 1u);
  EXPECT_EQ(c.presets[0].joint, JointType::kFillet);
}

TEST(DaemonConfig, ReadoutThreadFollowsTheVisionCpuUnlessGivenItsOwn) {
  const DaemonConfig follows =
      config_from_yaml(std::string(kGood) + "realtime: {trigger_cpu: 1, worker_cpu: 0}\n");
  EXPECT_EQ(follows.realtime.trigger_cpu, 1);
  EXPECT_EQ(follows.realtime.worker_cpu, 0);
  EXPECT_EQ(follows.realtime.readout_cpu, 0);
  const DaemonConfig own = config_from_yaml(
      std::string(kGood) + "realtime: {trigger_cpu: 1, readout_cpu: 1, worker_cpu: 0}\n");
  EXPECT_EQ(own.realtime.readout_cpu, 1);
  EXPECT_EQ(config_from_yaml(kGood).realtime.readout_cpu, -1);
}

struct BadCase {
  const char* yaml;
  const char* key;
  const char* reason;
};

TEST(DaemonConfig, APathTheFileSystemRefusesIsAConfigError) {
  // fuzz_daemon_config's finding: a file name longer than NAME_MAX made
  // std::filesystem::exists throw filesystem_error past the parser.
  const std::string long_name(300, 'x');
  for (const std::string& yaml :
       {"sensor_model: " + long_name + "\n" + kGood,
        "network: {port: 1}\ncamera: {backend: sim, sim: {scenario: " + long_name + "}}\n",
        "network: {port: 1}\ncamera: {backend: sim, sim: {pose_channel: " + long_name + "}}\n",
        "network: {port: 1}\ncamera: {backend: replay, replay: {folder: " + long_name + "}}\n"}) {
    const std::string e = error_of(yaml);
    EXPECT_NE(e.find(long_name), std::string::npos) << e;
    EXPECT_TRUE(e.find("does not exist") != std::string::npos ||
                e.find("not a folder") != std::string::npos)
        << e;
  }
}

TEST(DaemonConfig, BadValuesNameTheKeyAndTheReason) {
  const BadCase cases[] = {
      {"network: {port: 70000}\ncamera: {backend: sim}\n", "network.port", "0..65535"},
      {"network: {port: 1, bind_address: 1.2.3}\ncamera: {backend: sim}\n", "network.bind_address",
       "IPv4"},
      {"network: {port: 1, allowlist: [10.0.0.300]}\ncamera: {backend: sim}\n",
       "network.allowlist[0]", "IPv4"},
      {"network: {port: 1, timestamps: hardware}\ncamera: {backend: sim}\n", "network.timestamps",
       "clock: ptp"},
      {"network: {port: 1, prot: 2}\ncamera: {backend: sim}\n", "network", "prot"},
      {"network: {port: 1}\ncamera: {backend: gige}\n", "camera.backend", "sim, replay or aravis"},
      {"network: {port: 1}\ncamera: {backend: sim, roi: {x: 10, width: 512, height: 32}}\n",
       "camera.roi", "not inside"},
      {"network: {port: 1}\ncamera: {backend: sim, roi: {width: 4294967808, height: 32}}\n",
       "camera.roi.width", "1..65535"},
      {"network: {port: 1}\ncamera: {backend: sim, roi: {x: -4, width: 64, height: 32}}\n",
       "camera.roi.x", "0..65535"},
      {"network: {port: 1}\ncamera: {backend: sim, exposure_us: -1}\n", "camera.exposure_us",
       "(0, 1e6]"},
      {"network: {port: 1}\ncamera: {backend: sim, sim: {pace: fast}}\n", "camera.sim.pace",
       "real or virtual"},
      {"network: {port: 1}\ncamera: {backend: replay}\n", "camera", "replay"},
      {"network: {port: 1}\ncamera: {backend: replay, replay: {folder: no/such/dir}}\n",
       "camera.replay.folder", "not a folder"},
      {"network: {port: 1}\ncamera: {backend: sim}\nrealtime: {policy: strict}\n",
       "realtime.policy", "off, warn or fatal"},
      {"network: {port: 1}\ncamera: {backend: sim}\nrealtime: {trigger_priority: 120}\n",
       "realtime.trigger_priority", "1..99"},
      {"network: {port: 1}\ncamera: {backend: sim}\nrealtime: {readout_cpu: -3}\n",
       "realtime.readout_cpu", "-1 (not pinned) or 0..1023"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {joint: corner}\n", "vision.joint",
       "butt"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {stripe_method: magic}\n",
       "vision.stripe_method", "steger"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {max_gap_mm: 0}\n", "vision.max_gap_mm",
       "(0, 50]"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: {half_width_mm: -1}}\n",
       "vision.tracking.half_width_mm", "[0, 10] mm"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: {half_width_mm: .nan}}\n",
       "vision.tracking.half_width_mm", "finite"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: {max_age_frames: 0}}\n",
       "vision.tracking.max_age_frames", "1..100000"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: {min_sigma_mm: 0}}\n",
       "vision.tracking.min_sigma_mm", "(0, 1] mm"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: {gap_prior: maybe}}\n",
       "vision.tracking.gap_prior", ""},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: {window: 1}}\n",
       "vision.tracking", "window"},
      {"network: {port: 1}\ncamera: {backend: sim}\nvision: {tracking: 1.0}\n", "vision.tracking",
       "expected a map"},
      {"network: {port: 1}\ncamera: {backend: sim}\npresets: [{id: 0}]\n", "presets[0].id",
       "1..65535"},
      {"network: {port: 1}\ncamera: {backend: sim}\npresets: [{id: 2}, {id: 2}]\n", "presets[1].id",
       "twice"},
      {"network: {port: 1}\ncamera: {backend: sim}\nframe_buffers: 1\n", "frame_buffers", "2..16"},
      {"network: {port: 1}\ncamera: {backend: sim}\nrealtime: {slow_result_ms: 0}\n",
       "realtime.slow_result_ms", "(0, 10000]"},
      {"network: {port: 1}\ncamera: {backend: sim, sim: {faults: {missing_every: -1}}}\n",
       "camera.sim.faults.missing_every", ">= 0"},
      {"network: {port: 1}\ncamera: {backend: sim, sim: {faults: {late_ms: -5}}}\n",
       "camera.sim.faults.late_ms", "[0, 60000]"},
      {"camera: {backend: sim}\n", "network", "missing"},
      {"network: {port: 1}\ncamera: {backend: sim}\nsensor_model: /no/such/sensor.yaml\n",
       "sensor_model", "does not exist"},
  };
  for (const BadCase& c : cases) {
    const std::string msg = error_of(c.yaml);
    EXPECT_NE(msg.find(c.key), std::string::npos) << c.yaml << " -> " << msg;
    EXPECT_NE(msg.find(c.reason), std::string::npos) << c.yaml << " -> " << msg;
  }
}

// firmware/doc/config.md (the README's "Configuration keys" points there) is
// the manual of the config file: every key the parser accepts must be
// described there, as its full path in backticks.
TEST(DaemonConfig, ReadmeDescribesEveryKeyTheParserAccepts) {
  std::ifstream in(std::string(SEAMTRACK_SOURCE_DIR) + "/firmware/doc/config.md");
  ASSERT_TRUE(in) << "firmware/doc/config.md not readable";
  std::stringstream text;
  text << in.rdbuf();
  const std::string readme = text.str();
  const std::vector<std::string> keys = known_config_keys();
  // The list is the parser's own (daemon_config.cpp refuses everything else):
  // a sample of keys must be in it (a list that lost them would pass here
  // vacuously), and none twice.
  for (const char* k :
       {"frame_buffers", "network.receive_buffer_bytes", "realtime.lock_memory",
        "vision.quality_threshold", "network.bind_address", "sensor_id", "camera.exposure_us",
        "camera.sim.motion.weave_period_s", "presets[].roi.width", "realtime.slow_result_ms"}) {
    EXPECT_NE(std::find(keys.begin(), keys.end(), k), keys.end()) << k;
  }
  std::set<std::string> unique(keys.begin(), keys.end());
  EXPECT_EQ(unique.size(), keys.size());
  for (const std::string& k : keys) {
    EXPECT_NE(readme.find("`" + k + "`"), std::string::npos)
        << "firmware/doc/config.md does not describe the config key `" << k << "`";
  }
}

TEST(DaemonConfig, AKeyOutsideTheKnownListIsRefusedWithItsPath) {
  for (const char* yaml :
       {"network: {port: 1}\ncamera: {backend: sim}\nrealtime: {stack_kib: 64}\n",
        "network: {port: 1}\ncamera: {backend: sim, sim: {motion: {speed: 1}}}\n",
        "network: {port: 1}\ncamera: {backend: sim}\npresets: [{id: 1, name: a}]\n"}) {
    const std::string msg = error_of(yaml);
    EXPECT_NE(msg.find("unknown key"), std::string::npos) << yaml << " -> " << msg;
  }
}

}  // namespace
}  // namespace seamtrack::firmware::test
