# libgeom: lattice fill of boxes, walls and obstacles (and, later, hull meshes through CGAL).
file(GLOB GEOM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(geom STATIC ${GEOM_SOURCES})
target_include_directories(geom PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(geom PUBLIC sph)
