seamtrack_add_test(net_tests
  LABELS net
  SOURCES protocol_test.cpp udp_test.cpp validation_test.cpp ../firmware/test_support.cpp
  DEPS seamtrack::net seamtrack::firmware)
