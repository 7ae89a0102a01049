# bench/proto: speed of the binary device codec. `bench/proto/run <release build dir> <results dir>`.
add_library(proto_bench_streams STATIC streams.cpp)
target_link_libraries(proto_bench_streams PUBLIC rams::proto)
rams_project_target(proto_bench_streams)

add_executable(rams-bench-proto codec_benchmark.cpp)
target_link_libraries(rams-bench-proto PRIVATE proto_bench_streams rams::host_codec benchmark::benchmark)
rams_project_target(rams-bench-proto)

add_executable(proto_decoder_speed_smoke smoke.cpp)
target_link_libraries(proto_decoder_speed_smoke PRIVATE proto_bench_streams)
rams_project_target(proto_decoder_speed_smoke)
# Loose bounds, ~3x below what was measured (CPU time, 2-core CI machine): optimised ~600 MB/s -> the 200 MB/s
# goal itself; under ASan+UBSan (ci preset) ~200 MB/s -> 60 MB/s.
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  set(proto_speed_bound 60)
else()
  set(proto_speed_bound 200)
endif()
add_test(NAME proto_decoder_speed_smoke COMMAND proto_decoder_speed_smoke ${proto_speed_bound})
set_tests_properties(proto_decoder_speed_smoke PROPERTIES RUN_SERIAL TRUE LABELS "proto;bench" TIMEOUT 60)
