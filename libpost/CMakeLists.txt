# libpost: reading snapshot series and deriving the products of the paper's Section 4.
file(GLOB POST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(post STATIC ${POST_SOURCES})
target_include_directories(post PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(post PUBLIC sph)
