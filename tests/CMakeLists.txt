find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests: one executable per library area, discovered by CTest.
file(GLOB UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(unit_tests ${UNIT_SOURCES})
target_link_libraries(unit_tests PRIVATE sph geom post GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# Verification scenes (issue 2): a library of scene runners, the full study, and CI's reduced tests.
add_library(verification STATIC verification/scenes.cpp)
target_include_directories(verification PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/verification)
target_link_libraries(verification PUBLIC sph geom post)
target_compile_definitions(verification PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(verification_study verification/study.cpp)
target_link_libraries(verification_study PRIVATE verification)
add_executable(verification_tests verification/test_verification.cpp)
target_link_libraries(verification_tests PRIVATE verification GTest::gtest_main)
gtest_discover_tests(verification_tests PROPERTIES LABELS verification TIMEOUT 1500
                     DISCOVERY_TIMEOUT 60)

if(SPH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
