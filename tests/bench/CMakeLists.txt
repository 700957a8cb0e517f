# Benchmarks (Google Benchmark). Run by hand, never by CTest: they take seconds to hours.
find_package(benchmark REQUIRED)

add_executable(bench_dam_break_3d bench_dam_break_3d.cpp)
target_link_libraries(bench_dam_break_3d PRIVATE sph geom benchmark::benchmark)
target_compile_definitions(bench_dam_break_3d PRIVATE SPH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
