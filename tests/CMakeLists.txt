find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests: one executable per library area, discovered by CTest.
file(GLOB UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(unit_tests ${UNIT_SOURCES})
target_link_libraries(unit_tests PRIVATE sph geom post GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
