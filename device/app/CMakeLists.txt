# The portable device application (host and target): settings persistence, sensor front end,
# command handling, output. Built at -O2: Eigen is slow at -Os.
add_library(rams_app STATIC src/settings_store.cpp)
add_library(rams::app ALIAS rams_app)
target_include_directories(rams_app PUBLIC include)
target_link_libraries(rams_app PUBLIC rams::proto rams::drivers)
target_compile_options(rams_app PRIVATE -O2)
rams_project_target(rams_app)
