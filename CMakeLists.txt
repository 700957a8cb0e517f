cmake_minimum_required(VERSION 3.25)
project(kcs_sph VERSION 0.1.0 LANGUAGES C CXX)

# Release by default: the hot loops are the product.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(SPH_NATIVE "Tune for this machine's CPU (-march=native)" ON)
option(SPH_BUILD_TESTS "Build the tests" ON)
option(SPH_BUILD_BENCH "Build the benchmarks" ON)
option(SPH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

add_compile_options(-Wall -Wextra)
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  # -fno-math-errno lets sqrt vectorise; no -ffast-math, so results stay IEEE and reproducible.
  add_compile_options(-O3 -fno-math-errno -fno-trapping-math)
  if(SPH_NATIVE)
    add_compile_options(-march=native)
  endif()
endif()
if(SPH_SANITIZE)
  # Every finding is fatal (UBSan would otherwise print and carry on); -g for readable traces.
  # -O1: CGAL's translation units take tens of minutes to compile instrumented at -O3.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g -O1)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
endif()

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(PkgConfig REQUIRED)
pkg_check_modules(TOMLPP REQUIRED IMPORTED_TARGET tomlplusplus)

add_subdirectory(libsph)
add_subdirectory(libgeom)
add_subdirectory(libpost)
add_subdirectory(apps)

if(SPH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
