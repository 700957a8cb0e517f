# libpost: reading snapshot series and deriving the products of the paper's Section 4.
# VTK stays inside libpost's .cpp files (PRIVATE): no header of libpost includes it.
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel FiltersCore IOXML)
file(GLOB POST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(post STATIC ${POST_SOURCES})
target_include_directories(post PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(post PUBLIC sph PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::FiltersCore
                                                VTK::IOXML)
