# The portable device application (host and target): settings persistence, sensor front end,
# command handling, output. Built at -O2: Eigen is slow at -Os.
add_library(rams_app STATIC src/settings_store.cpp src/sensor_front_end.cpp src/sample_scheduler.cpp
                           src/application.cpp src/command_handler.cpp src/calibration_transaction.cpp)
add_library(rams::app ALIAS rams_app)
target_include_directories(rams_app PUBLIC include)
target_link_libraries(rams_app PUBLIC rams::proto rams::drivers rams::core)
target_compile_options(rams_app PRIVATE -O2)
rams_project_target(rams_app)
# The angle engine's headers are held to their owner's warning set, not re-judged by the instantiations
# here (GCC 12 reports -Wuninitialized inside Eigen copies of its window buffers).
target_include_directories(rams_app SYSTEM PUBLIC ${PROJECT_SOURCE_DIR}/device/core/include)
