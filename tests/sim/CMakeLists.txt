rams_gtest(NAME sim_tests SOURCES simulator_test.cpp LIBS rams::sim ENGINE LABELS sim)

# The simulator feeds the QEMU firmware image: its headers must compile for the Cortex-M4F with the
# firmware's restrictions (no heap, exceptions or RTTI).
find_program(RAMS_ARM_GXX arm-none-eabi-g++)
if(RAMS_ARM_GXX)
  get_target_property(rams_sim_eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  add_test(NAME sim.target_compile
    COMMAND ${RAMS_ARM_GXX} -std=c++20 -O2 -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
            -fno-exceptions -fno-rtti -fno-threadsafe-statics
            -DEIGEN_NO_MALLOC -DEIGEN_DONT_VECTORIZE -DEIGEN_NO_DEBUG
            -Wall -Wextra -Wpedantic -Wshadow -Werror
            -I${PROJECT_SOURCE_DIR}/device/sim/include -I${PROJECT_SOURCE_DIR}/device/core/include
            -isystem ${rams_sim_eigen_include}
            -c ${PROJECT_SOURCE_DIR}/device/sim/target_check.cpp -o ${CMAKE_CURRENT_BINARY_DIR}/target_check.o)
  set_tests_properties(sim.target_compile PROPERTIES LABELS sim TIMEOUT 120)
endif()
