# rams::core: the portable angle engine (header-only; host in double or float, Cortex-M4F in float).
add_library(rams_core INTERFACE)
add_library(rams::core ALIAS rams_core)
target_include_directories(rams_core INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_core INTERFACE Eigen3::Eigen)
target_compile_features(rams_core INTERFACE cxx_std_20)
