#include "seamtrack/core/config.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace seamtrack {
namespace {

// Expects `fn` to throw a ConfigError whose key and reason contain the given
// fragments, and whose message names the source.
template <typename Fn>
void expect_config_error(Fn fn, const std::string& key, const std::string& reason_part) {
  try {
    fn();
    FAIL() << "expected a ConfigError for key '" << key << "'";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(e.reason().find(reason_part), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("test.yaml"), std::string::npos) << e.what();
  }
}

TEST(Config, TransformRoundTripsExactly) {
  const Transform T = make_transform(
      Eigen::Vector3d(1.0 / 3.0, -2e-7, 1234.5678901234567),
      Eigen::Quaterniond(Eigen::AngleAxisd(0.123456789, Eigen::Vector3d(1, 2, 3).normalized())));
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap << YAML::Key << "T_N_S" << YAML::Value;
  emit_transform(out, T);
  out << YAML::EndMap;
  const ConfigNode root = ConfigNode::parse(out.c_str(), "test.yaml");
  const Transform back = root.at("T_N_S").as_transform();
  EXPECT_EQ(back.translation(), T.translation());
  EXPECT_LT(rotation_angle_between(back, T), 1e-15);
  // The text itself carries w first.
  EXPECT_NE(std::string(out.c_str()).find("q_wxyz"), std::string::npos);
}

TEST(Config, ReadsNestedValuesWithPaths) {
  const ConfigNode root = ConfigNode::parse("a: {b: {c: 2.5}}\nlist: [1, 2, 3]\n", "test.yaml");
  EXPECT_DOUBLE_EQ(root.at("a").at("b").get_double("c"), 2.5);
  EXPECT_EQ(root.at("a").at("b").at("c").path(), "a.b.c");
  EXPECT_EQ(root.at("list").as_doubles().size(), 3u);
  EXPECT_DOUBLE_EQ(root.get_double("missing", 7.0), 7.0);
}

TEST(Config, MissingKeyIsNamed) {
  const ConfigNode root = ConfigNode::parse("a: {b: 1}\n", "test.yaml");
  expect_config_error([&] { (void)root.at("a").at("c"); }, "a.c", "missing key");
}

TEST(Config, WrongTypeIsNamed) {
  const ConfigNode root = ConfigNode::parse("a: abc\nb: [1, 2]\nc: 1.5\n", "test.yaml");
  expect_config_error([&] { (void)root.get_double("a"); }, "a", "expected a number");
  expect_config_error([&] { (void)root.get_double("b"); }, "b", "expected a scalar");
  expect_config_error([&] { (void)root.get_int("c"); }, "c", "expected an integer");
  expect_config_error([&] { (void)root.at("c").as_array<3>(); }, "c", "expected a sequence");
  expect_config_error([&] { (void)root.at("b").as_array<3>(); }, "b", "expected 3 numbers");
}

TEST(Config, NonFiniteNumbersAreRefused) {
  const ConfigNode root = ConfigNode::parse("a: .nan\nb: .inf\nc: 1e999\n", "test.yaml");
  expect_config_error([&] { (void)root.get_double("a"); }, "a", "finite");
  expect_config_error([&] { (void)root.get_double("b"); }, "b", "finite");
  expect_config_error([&] { (void)root.get_double("c"); }, "c", "finite");
}

TEST(Config, NonUnitQuaternionIsRefused) {
  const ConfigNode root =
      ConfigNode::parse("T: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0.2]}\n", "test.yaml");
  expect_config_error([&] { (void)root.at("T").as_transform(); }, "T.q_wxyz", "unit quaternion");
}

TEST(Config, HandTypedQuaternionIsNormalised) {
  const ConfigNode root =
      ConfigNode::parse("T: {t_mm: [0, 0, 0], q_wxyz: [0.7071, 0.7071, 0, 0]}\n", "test.yaml");
  const Transform T = root.at("T").as_transform();
  EXPECT_TRUE(is_valid_rigid(T, 1e-12));
}

TEST(Config, UnknownKeyInClosedSchemaIsNamed) {
  const ConfigNode root =
      ConfigNode::parse("T: {t_mm: [0, 0, 0], q_xyzw: [1, 0, 0, 0]}\n", "test.yaml");
  expect_config_error([&] { (void)root.at("T").as_transform(); }, "T.q_xyzw", "unknown key");
}

TEST(Config, ANonScalarKeyIsRefusedAsAConfigError) {
  // fuzz_render_scenario's finding: a flow sequence as a key made
  // reject_unknown_keys throw YAML::BadConversion instead of a ConfigError.
  const ConfigNode root =
      ConfigNode::parse("T: {[t_mm, 1]: 0.5, q_wxyz: [1, 0, 0, 0]}\n", "test.yaml");
  expect_config_error(
      [&] {
        root.at("T").reject_unknown_keys({"t_mm", "q_wxyz"});
      },
      "T", "a key must be a scalar, got a sequence");
  expect_config_error([&] { (void)root.at("T").as_transform(); }, "T", "a key must be a scalar");
}

TEST(Config, SyntaxErrorNamesTheLine) {
  try {
    (void)ConfigNode::parse("a: 1\nb: [1, 2\n", "test.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(e.reason().find("line"), std::string::npos) << e.what();
  }
}

TEST(Config, MissingFileIsNamed) {
  try {
    (void)ConfigNode::load_file("/nonexistent/dir/test.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/test.yaml"), std::string::npos);
    EXPECT_EQ(e.reason(), "no such file");
  }
}

}  // namespace
}  // namespace seamtrack
