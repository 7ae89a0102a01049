# tests/host: the host library's logger and options layer (rams::host); the device link, translation and the
# gateway loop are tested in tests/gateway, the codec in tests/proto.
rams_gtest(NAME host_unit_tests SOURCES log_test.cpp options_test.cpp failover_schedule_test.cpp LIBS rams::host LABELS host TIMEOUT 60)
