cmake_minimum_required(VERSION 3.18)
project(snow_core LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Debian's OpenVDB ships its FindOpenVDB.cmake here (needs Boost iostreams).
list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB)
find_package(OpenVDB REQUIRED)
find_package(TBB REQUIRED)
find_package(Python 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_STRIP_TRAILING_WHITESPACE OUTPUT_VARIABLE nanobind_ROOT)
find_package(nanobind CONFIG REQUIRED)

# The engine: a static library with our warnings as errors.
file(GLOB SNOW_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(snow_engine STATIC ${SNOW_CORE_SOURCES})
target_include_directories(snow_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(snow_engine PUBLIC OpenVDB::openvdb TBB::tbb)
target_compile_options(snow_engine PRIVATE -Wall -Wextra -Werror)

# The Python module `snow_core`.
file(GLOB SNOW_CORE_BINDINGS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
nanobind_add_module(snow_core NB_STATIC ${SNOW_CORE_BINDINGS})
target_link_libraries(snow_core PRIVATE snow_engine)
target_compile_options(snow_core PRIVATE -Wall -Wextra -Werror)
install(TARGETS snow_core LIBRARY DESTINATION .)
