# libgeom: lattice fill of boxes, walls and obstacles, and of hull meshes: import through assimp,
# checks, repairs and distance queries through CGAL (both private: no CGAL or assimp type in a
# header of libgeom, and nothing of them reaches libsph).
set(CGAL_DO_NOT_WARN_ABOUT_CMAKE_BUILD_TYPE TRUE)
find_package(CGAL 5.5 REQUIRED)
find_package(assimp REQUIRED)
file(GLOB GEOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(geom STATIC ${GEOM_SOURCES})
target_include_directories(geom PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(geom PUBLIC sph PRIVATE CGAL::CGAL assimp::assimp)
