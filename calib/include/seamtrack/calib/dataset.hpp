// Files of the hand-eye calibration: the data set a user writes (flange poses
// or joint angles with a robot model; the sensor's point measurements, sphere
// profiles, chessboard corners or images), the result YAML that seamtrackd
// and the robot side read (top-level key T_N_S), the stdout report and the
// PNG of residuals per pose. Formats in calib/README.md and calib/doc/files.md.
//
// Loading throws ConfigError naming the file, the key ("observations[3].p_S_mm")
// and the reason. Tools only: allocates, throws, does file I/O; not for the
// frame path. Thread safe (no shared state).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "seamtrack/calib/handeye.hpp"
#include "seamtrack/calib/synthetic.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/schema.hpp"
#include "seamtrack/core/sensor_model.hpp"

namespace seamtrack::calib {

struct HandEyeDataset {
  std::string source;
  std::string kind;  // "point" or "board"
  std::vector<PointObservation> points;
  std::vector<BoardObservation> boards;
  std::optional<SensorModel> sensor;  // board sets (and point sets that name one)
  ChessboardSpec board;
  std::vector<std::string> notes;  // e.g. sphere-fit warnings per observation
  // Synthetic sets (seamtrack calib synth): the true T_N_S, for the report's
  // achieved error; not used by the calibration.
  std::optional<Transform> truth_T_N_S;
};

// The keys of the two kinds of set, as the reader enforces them (`seamtrack
// schema handeye-point|handeye-board`; the tables are in calib/doc/files.md).
const FileSchema& handeye_point_schema();
const FileSchema& handeye_board_schema();

// Reads a data set: `kind` picks the schema, which the whole file must pass
// before any value is used; what no single key shows (one of T_B_N / q_deg,
// joint limits, the corner count, numbers in metres) is checked after.
// Relative paths inside it (sensor, robot_model, images) are relative to the
// file's directory.
HandEyeDataset load_handeye_dataset(const std::filesystem::path& file);

// Writes synthetic sets in the same format (flange poses; point sets as p_S
// or, for spheres, as profiles; board sets as corner pixels).
void save_point_dataset(const SyntheticPointSet& set, const SyntheticOptions& options,
                        const std::filesystem::path& file);
void save_board_dataset(const SyntheticBoardSet& set, const SyntheticOptions& options,
                        const ChessboardSpec& board, const std::filesystem::path& sensor_file,
                        const std::filesystem::path& file);

std::string handeye_result_yaml(const HandEyeResult& result, const std::string& dataset_source);
std::string handeye_report(const HandEyeResult& result, const std::string& dataset_source);
// Bar chart of each pose's residual (outliers red); returns false (with
// *error) if the file cannot be written.
bool write_residual_png(const HandEyeResult& result, const std::filesystem::path& file,
                        std::string* error);

}  // namespace seamtrack::calib
