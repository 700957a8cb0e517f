# libsph: the delta-SPH solver. Depends on OpenMP, HDF5 (C API) and toml++; never on CGAL or VTK.
file(GLOB SPH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(sph STATIC ${SPH_SOURCES})
target_include_directories(sph PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(sph SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
target_link_libraries(sph PUBLIC OpenMP::OpenMP_CXX PRIVATE ${HDF5_C_LIBRARIES} PkgConfig::TOMLPP)
target_compile_definitions(sph PRIVATE SPH_VERSION="${PROJECT_VERSION}")
