find_package(benchmark REQUIRED)

# A Google Benchmark executable over the host library, with the shared GL helper.
function(hoplan_benchmark name)
  add_executable(${name} ${name}.cpp gl_bench.cpp)
  target_link_libraries(${name} PRIVATE hoplan_host benchmark::benchmark)
  target_include_directories(${name} PRIVATE ${CMAKE_SOURCE_DIR})
  hoplan_set_warnings(${name})
endfunction()

# OpenCV's imgproc is the named peer of the raster benchmark (nuPlan-style raster
# builders draw with cv2.fillPoly / cv2.polylines). Optional: without it the peer rows
# are left out and the build says so.
find_path(HOPLAN_OPENCV_INCLUDE opencv2/imgproc.hpp PATH_SUFFIXES opencv4)
find_library(HOPLAN_OPENCV_CORE opencv_core)
find_library(HOPLAN_OPENCV_IMGPROC opencv_imgproc)

hoplan_benchmark(bench_raster)
if(HOPLAN_OPENCV_INCLUDE AND HOPLAN_OPENCV_CORE AND HOPLAN_OPENCV_IMGPROC)
  target_include_directories(bench_raster SYSTEM PRIVATE ${HOPLAN_OPENCV_INCLUDE})
  target_link_libraries(bench_raster PRIVATE ${HOPLAN_OPENCV_IMGPROC} ${HOPLAN_OPENCV_CORE})
  target_compile_definitions(bench_raster PRIVATE HOPLAN_HAVE_OPENCV=1)
else()
  message(STATUS "OpenCV imgproc not found (libopencv-imgproc-dev): raster peer benchmark disabled")
endif()

# libtorch (Debian's libtorch-dev, CPU) is the named peer of the collision-map
# benchmark, and a benchmark-only dependency: hoplan's runtime never links it.
find_package(Torch QUIET)
hoplan_benchmark(bench_collision)
hoplan_benchmark(bench_conv2d)
hoplan_benchmark(bench_gpu_peak)
hoplan_benchmark(bench_cpu_peak)
if(Torch_FOUND)
  hoplan_benchmark(bench_network)
  target_link_libraries(bench_network PRIVATE ${TORCH_LIBRARIES})
  target_link_libraries(bench_conv2d PRIVATE ${TORCH_LIBRARIES})
  target_compile_definitions(bench_conv2d PRIVATE HOPLAN_HAVE_TORCH=1)
  target_link_libraries(bench_collision PRIVATE ${TORCH_LIBRARIES})
  target_compile_definitions(bench_collision PRIVATE HOPLAN_HAVE_TORCH=1)
  # Torch's headers are not -Wshadow/-Wconversion clean: treat them as system headers.
  get_target_property(torch_inc torch INTERFACE_INCLUDE_DIRECTORIES)
  if(torch_inc)
    target_include_directories(bench_collision SYSTEM PRIVATE ${torch_inc})
    target_include_directories(bench_conv2d SYSTEM PRIVATE ${torch_inc})
    target_include_directories(bench_network SYSTEM PRIVATE ${torch_inc})
  endif()
  if(TARGET hoplan_train)
    hoplan_benchmark(bench_train)
    target_link_libraries(bench_train PRIVATE hoplan_train)
  endif()
else()
  message(STATUS "libtorch not found (libtorch-dev): collision peer benchmark disabled")
endif()

add_executable(bench_solver bench_solver.cpp)
target_link_libraries(bench_solver PRIVATE hoplan_host)
hoplan_set_warnings(bench_solver)

hoplan_benchmark(bench_nn_ops)

# The simulator's controller: one step's tracking, and the planner's rollout through it.
add_executable(bench_sim bench_sim.cpp)
target_link_libraries(bench_sim PRIVATE hoplan_host benchmark::benchmark)
target_include_directories(bench_sim PRIVATE ${CMAKE_SOURCE_DIR})
hoplan_set_warnings(bench_sim)

hoplan_benchmark(bench_features)
target_compile_definitions(bench_features PRIVATE HOPLAN_FIXTURES="${CMAKE_SOURCE_DIR}/tests/fixtures")

# The nearest-neighbour-copy yardstick between a training and a judging suite (a command, not a benchmark).
add_executable(nn_copy nn_copy.cpp)
target_link_libraries(nn_copy PRIVATE hoplan_host)
hoplan_set_warnings(nn_copy)
