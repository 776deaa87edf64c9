# A CMake project outside this tree that consumes an installed quadnmpc, as PX4 or a ROS 2 package
# would:
#   cmake -S c_runtime/examples/consumer -B /tmp/consumer -DCMAKE_PREFIX_PATH=<prefix> [-DQN_STATIC=ON]
cmake_minimum_required(VERSION 3.13)
project(quadnmpc_consumer C)

option(QN_STATIC "link libquadnmpc.a (quadnmpc::quadnmpc_static) instead of the shared library" OFF)
find_package(quadnmpc 0.1 CONFIG REQUIRED)

add_executable(consumer consumer.c)
set_target_properties(consumer PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_compile_options(consumer PRIVATE -Wall -Wextra -Werror)
target_compile_definitions(consumer PRIVATE QN_PACKAGE_VERSION="${quadnmpc_VERSION}")
if(QN_STATIC)
  target_link_libraries(consumer PRIVATE quadnmpc::quadnmpc_static)
else()
  target_link_libraries(consumer PRIVATE quadnmpc::quadnmpc)
endif()
