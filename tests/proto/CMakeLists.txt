# Tests of the binary device codec (rams::proto, rams::host_codec) against proto/vectors/frames.
set(frame_vectors ${PROJECT_SOURCE_DIR}/proto/vectors/frames)
if(NOT EXISTS ${frame_vectors})
  set(frame_vectors ${CMAKE_CURRENT_SOURCE_DIR}/../../proto/vectors/frames)
endif()

add_library(proto_golden_cases STATIC golden_cases.cpp)
target_link_libraries(proto_golden_cases PUBLIC rams::host_codec)
target_compile_definitions(proto_golden_cases PUBLIC RAMS_FRAME_VECTOR_DIR="${frame_vectors}")
rams_test_support(proto_golden_cases)

# Not a test: rewrites the golden vectors after a deliberate layout change.
add_executable(proto_write_vectors write_vectors.cpp)
target_link_libraries(proto_write_vectors PRIVATE proto_golden_cases)
rams_project_target(proto_write_vectors)

rams_gtest(NAME proto_tests
  SOURCES test_cobs_crc.cpp test_golden_vectors.cpp test_round_trip.cpp test_decoder_robustness.cpp
          test_host_codec.cpp
  LIBS proto_golden_cases
  LABELS proto)

if(TARGET rams::core)
  rams_gtest(NAME proto_core_mirror_tests SOURCES test_core_mirror.cpp LIBS rams::proto rams::core LABELS proto)
endif()

find_program(RAMS_ARM_CXX arm-none-eabi-g++)
find_program(RAMS_ARM_NM arm-none-eabi-nm)
if(RAMS_ARM_CXX AND RAMS_ARM_NM)
  get_target_property(proto_sources rams_proto SOURCES)
  get_target_property(proto_source_dir rams_proto SOURCE_DIR)
  set(cross_sources ${CMAKE_CURRENT_SOURCE_DIR}/firmware_probe.cpp)
  foreach(source IN LISTS proto_sources)
    list(APPEND cross_sources ${proto_source_dir}/${source})
  endforeach()
  string(REPLACE ";" "|" cross_sources_arg "${cross_sources}")
  add_test(NAME proto_firmware_compile
    COMMAND ${CMAKE_COMMAND} -DCXX=${RAMS_ARM_CXX} -DNM=${RAMS_ARM_NM} -DINCLUDE=${proto_source_dir}/include
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/firmware_objects "-DSOURCES=${cross_sources_arg}"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/firmware_compile_check.cmake)
  set_tests_properties(proto_firmware_compile PROPERTIES LABELS proto TIMEOUT 120)
else()
  message(WARNING "arm-none-eabi-g++ not found: proto_firmware_compile test not registered")
endif()
