# seamtrack::core: what every part shares (transforms and their file form,
# YAML reading with named errors, time units, the sensor model).
seamtrack_add_library(core
  SOURCES src/transform.cpp src/config.cpp src/schema.cpp src/sensor_model.cpp src/seam.cpp
    src/seam_path.cpp
  PUBLIC_DEPS Eigen3::Eigen yaml-cpp)
