# seamtrack::net (README.md, "The parts"): the wire protocol (PROTOCOL.md) and
# the UDP endpoint. Used by the sensor (firmware/) and the robot side (robot/).
seamtrack_add_library(net
  SOURCES src/protocol.cpp src/udp.cpp src/probe.cpp
  PUBLIC_DEPS seamtrack::core
  PRIVATE_DEPS Threads::Threads)
