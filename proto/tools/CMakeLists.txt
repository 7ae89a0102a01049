# Host programs that turn proto's tables into files other parts of the build read.
add_executable(rams-names-json names_json.cpp)
target_link_libraries(rams-names-json PRIVATE rams::proto nlohmann_json::nlohmann_json)
rams_project_target(rams-names-json)
