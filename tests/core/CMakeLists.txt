# Unit tests of the angle engine (device/core).
rams_gtest(NAME core_tests
  SOURCES rotation_test.cpp axis_test.cpp zero_velocity_test.cpp engine_test.cpp sign_test.cpp
          motion_onset_test.cpp lever_model_test.cpp
  LIBS rams::core rams::sim
  ENGINE
  LABELS core
  TIMEOUT 120)

# The headers must build as they will on the Cortex-M4F: no exceptions, no RTTI, no heap in Eigen. Checked with
# the target's own compiler (a host object library with the same flags only repeated this, at a minute of
# sanitized compile); the firmware preset then builds the real images.
find_program(RAMS_ARM_GXX arm-none-eabi-g++)
if(RAMS_ARM_GXX)
  get_target_property(rams_eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  add_test(NAME core_cortex_m4f_compile
    COMMAND ${RAMS_ARM_GXX} -std=c++20 -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -O2
            -fno-exceptions -fno-rtti -Wall -Wextra -Wpedantic -Wshadow -Werror
            -DEIGEN_NO_MALLOC -DEIGEN_NO_DEBUG -DEIGEN_DONT_VECTORIZE
            -I${CMAKE_SOURCE_DIR}/device/core/include -isystem ${rams_eigen_include}
            -c ${CMAKE_CURRENT_SOURCE_DIR}/freestanding_check.cpp -o ${CMAKE_CURRENT_BINARY_DIR}/freestanding_check_m4f.o)
  set_tests_properties(core_cortex_m4f_compile PROPERTIES LABELS core TIMEOUT 900)
endif()
