find_package(GTest REQUIRED)
include(GoogleTest)

# Unit tests: one executable per library area, discovered by CTest.
file(GLOB UNIT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*.cpp)
add_executable(unit_tests ${UNIT_SOURCES})
target_link_libraries(unit_tests PRIVATE sph geom post GTest::gtest_main)
target_compile_definitions(unit_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(unit_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS}) # snapshot tests craft files
target_link_libraries(unit_tests PRIVATE ${HDF5_C_LIBRARIES})
gtest_discover_tests(unit_tests PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# Unit tests of the hull pipeline (libgeom, CGAL/assimp) and of sph-post's products (libpost, VTK),
# one executable each so that each compiles on its own.
foreach(area geom post reliability)
  file(GLOB AREA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*.cpp)
  if(AREA_SOURCES)
    add_executable(${area}_tests ${AREA_SOURCES})
    target_link_libraries(${area}_tests PRIVATE sph geom post GTest::gtest_main)
    target_compile_definitions(${area}_tests PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                     SPH_BINARY_DIR="${PROJECT_BINARY_DIR}")
    set(area_labels unit)
    if(area STREQUAL "reliability")
      # Crash safety, bad input, fuzzing (issue 7): runs the built tools, crafts HDF5 files.
      list(APPEND area_labels reliability)
      add_dependencies(${area}_tests sph-run kcs-prep)
      target_include_directories(${area}_tests SYSTEM PRIVATE ${HDF5_INCLUDE_DIRS})
      target_link_libraries(${area}_tests PRIVATE ${HDF5_C_LIBRARIES})
    endif()
    gtest_discover_tests(${area}_tests PROPERTIES LABELS "${area_labels}" DISCOVERY_TIMEOUT 60)
  endif()
endforeach()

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

# Stability suite on stiff and extreme cases (issue 7), reduced forms.
add_executable(stability_tests verification/test_stability.cpp)
target_link_libraries(stability_tests PRIVATE verification GTest::gtest_main)
gtest_discover_tests(stability_tests PROPERTIES LABELS stability TIMEOUT 1500 DISCOVERY_TIMEOUT 60)

if(SPH_BUILD_BENCH)
  add_subdirectory(bench)
endif()
