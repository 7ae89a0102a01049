# libFuzzer targets (fuzz preset only: clang, RAMS_FUZZ=ON). Each fuzzer is one call:
#   rams_fuzzer(NAME n SOURCES ... LIBS ... CORPUS <seed dir> [HEX_CORPUS] [SECONDS s])
# registers ctest `n`, which fuzzes for SECONDS (default 20) starting from the seeds; any crash, sanitizer
# report or leak fails it. New inputs go to a work corpus in the build tree, never into the source tree.
# HEX_CORPUS: the seeds are golden-vector hex files (proto/vectors/frames) and are converted to binary first.
# Libraries under proto/ are already instrumented for coverage in this build (see proto/CMakeLists.txt).
set(RAMS_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)

add_executable(rams_hex_to_corpus hex_to_corpus.cpp)
target_include_directories(rams_hex_to_corpus PRIVATE ${PROJECT_SOURCE_DIR}/tests/proto)
rams_project_target(rams_hex_to_corpus)

function(rams_fuzzer)
  cmake_parse_arguments(F "HEX_CORPUS" "NAME;CORPUS;SECONDS" "SOURCES;LIBS" ${ARGN})
  if(NOT F_SECONDS)
    set(F_SECONDS 20)
  endif()
  add_executable(${F_NAME} ${F_SOURCES})
  target_link_libraries(${F_NAME} PRIVATE ${F_LIBS})
  target_compile_options(${F_NAME} PRIVATE ${RAMS_FUZZ_FLAGS})
  target_link_options(${F_NAME} PRIVATE ${RAMS_FUZZ_FLAGS})
  rams_project_target(${F_NAME})

  set(work ${CMAKE_CURRENT_BINARY_DIR}/${F_NAME}_corpus)
  if(F_HEX_CORPUS)
    add_test(NAME ${F_NAME}_seeds COMMAND rams_hex_to_corpus ${F_CORPUS} ${work})
    set(seeds "")
  else()
    add_test(NAME ${F_NAME}_seeds COMMAND ${CMAKE_COMMAND} -E make_directory ${work})
    set(seeds ${F_CORPUS})
  endif()
  set_tests_properties(${F_NAME}_seeds PROPERTIES FIXTURES_SETUP ${F_NAME}_corpus LABELS fuzz TIMEOUT 60)
  add_test(NAME ${F_NAME}
    COMMAND ${F_NAME} -max_total_time=${F_SECONDS} -timeout=10 -rss_limit_mb=1024 -print_final_stats=1
            -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/${F_NAME}- ${work} ${seeds})
  math(EXPR timeout "${F_SECONDS} + 120")
  set_tests_properties(${F_NAME} PROPERTIES FIXTURES_REQUIRED ${F_NAME}_corpus LABELS fuzz TIMEOUT ${timeout})
endfunction()

rams_fuzzer(NAME frame_decoder_fuzzer SOURCES frame_decoder_fuzzer.cpp LIBS rams::host_codec
            CORPUS ${PROJECT_SOURCE_DIR}/proto/vectors/frames HEX_CORPUS)
rams_fuzzer(NAME json_message_fuzzer SOURCES json_message_fuzzer.cpp LIBS rams::proto_json CORPUS ${PROJECT_SOURCE_DIR}/proto/vectors/json)
