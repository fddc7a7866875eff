seamtrack_add_test(net_tests
  LABELS net
  SOURCES protocol_test.cpp udp_test.cpp
  DEPS seamtrack::net)
