# rams::sim: the IMU-on-a-hinge simulator (header-only; host and Cortex-M4F). Its glue to the chip models is in
# feed/ (rams::sim_feed, added by device/CMakeLists.txt after drivers/), the QEMU board layer that runs it in
# qemu-netduinoplus2/, the host simulated device in device/.
add_library(rams_sim INTERFACE)
add_library(rams::sim ALIAS rams_sim)
target_include_directories(rams_sim INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
if(TARGET rams::core)
  target_link_libraries(rams_sim INTERFACE rams::core)
else()  # until device/core defines its target: the simulator needs only its types header
  target_include_directories(rams_sim INTERFACE ${PROJECT_SOURCE_DIR}/device/core/include)
  target_link_libraries(rams_sim INTERFACE Eigen3::Eigen)
endif()

if(CMAKE_CROSSCOMPILING)
  # The firmware build proves the headers compile for the target with the firmware's flags.
  add_library(rams_sim_target_check OBJECT target_check.cpp)
  target_link_libraries(rams_sim_target_check PRIVATE rams::sim)
  target_compile_definitions(rams_sim_target_check PRIVATE EIGEN_NO_MALLOC EIGEN_DONT_VECTORIZE EIGEN_NO_DEBUG)
  rams_project_target(rams_sim_target_check)
endif()

if(NOT CMAKE_CROSSCOMPILING AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/device/CMakeLists.txt)
  add_subdirectory(device)
endif()
