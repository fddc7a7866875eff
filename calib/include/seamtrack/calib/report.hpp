// The hand-eye calibration report: one self-contained HTML page (index.html)
// with PNG plots beside it, for the cell's documents.
//
// Plots: residuals.png (each pose's residual, outliers red), poses.png (the
// pose set seen from the sensor: where the feature or board centre was in S,
// and each pose's viewing direction z_S as tilt and azimuth about their
// mean), sigma.png (the reported 1-sigma of each component of T_N_S) and
// predicted.png (the Cramer-Rao bound of the same poses at the estimate
// beside the reported 1-sigma and, when the data set carries its truth, the
// achieved error). The page's figures carry ids (e.g. id="sigma_t_x") and
// equal the result YAML's (handeye_result_yaml) to the printed digits.
//
// Tools only (allocates, file I/O); thread safe.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "seamtrack/calib/dataset.hpp"
#include "seamtrack/calib/handeye.hpp"

namespace seamtrack::calib {

// The report's file names, in the order the page shows them.
std::vector<std::string> handeye_report_files();

// Writes the page and its plots into `dir` (an existing, empty folder; the
// CLI stages it). The prediction is the bound of the inlier observations at
// the result; the achieved error needs data_set.truth_T_N_S. False with
// *error naming the file that could not be written.
bool write_handeye_report(const HandEyeResult& result, const HandEyeDataset& data_set,
                          const std::filesystem::path& dir, std::string* error);

}  // namespace seamtrack::calib
