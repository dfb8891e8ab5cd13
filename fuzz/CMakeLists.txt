# libFuzzer harnesses (docs/hardening.md; scripts/fuzz builds and runs them). Clang only.
# The modules the harnesses reach are compiled with -fsanitize=fuzzer-no-link (coverage for the
# fuzzer), AddressSanitizer and UndefinedBehaviorSanitizer, and with the conventional
# FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION, which skips file checksums so that mutated inputs reach
# the parsing behind them. Never ship these builds.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "PICKPOSE_BUILD_FUZZERS needs clang (cmake -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang)")
endif()

set(PICKPOSE_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)
foreach(module core io geometry ppf learn)
  if(TARGET pickpose_${module})
    target_compile_options(pickpose_${module} PRIVATE -fsanitize=fuzzer-no-link ${PICKPOSE_FUZZ_SANITIZERS})
    target_compile_definitions(pickpose_${module} PRIVATE FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION=1)
  endif()
endforeach()

# pickpose_fuzzer(NAME DEPS ...): fuzz/NAME.cpp as the libFuzzer binary bin/NAME.
function(pickpose_fuzzer name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${PICKPOSE_FUZZ_SANITIZERS} -Wall -Wextra)
  target_compile_definitions(${name} PRIVATE FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION=1)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer ${PICKPOSE_FUZZ_SANITIZERS})
endfunction()

pickpose_fuzzer(fuzz_ply DEPS pickpose::io)
pickpose_fuzzer(fuzz_pcd DEPS pickpose::io)
pickpose_fuzzer(fuzz_obj DEPS pickpose::io)
pickpose_fuzzer(fuzz_image DEPS pickpose::io)
pickpose_fuzzer(fuzz_bop_json DEPS pickpose::io)
pickpose_fuzzer(fuzz_results_csv DEPS pickpose::io)
pickpose_fuzzer(fuzz_config DEPS pickpose::io pickpose::geometry pickpose::ppf)
pickpose_fuzzer(fuzz_ppf_model DEPS pickpose::ppf)
if(TARGET pickpose::learn)
  pickpose_fuzzer(fuzz_autoencoder_weights DEPS pickpose::learn)
endif()
# The request parser alone (server/request.cpp depends on io and geometry only): the fuzz build
# needs neither cpp-httplib nor the pipeline behind the server.
if(EXISTS ${PROJECT_SOURCE_DIR}/src/pickpose/server/request.cpp)
  pickpose_fuzzer(fuzz_detect_request DEPS pickpose::io pickpose::geometry nlohmann_json::nlohmann_json)
  target_sources(fuzz_detect_request PRIVATE ${PROJECT_SOURCE_DIR}/src/pickpose/server/request.cpp)
endif()

# Seeds written by the library's writers (scripts/fuzz runs it before fuzzing).
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE pickpose::io pickpose::ppf)
target_compile_options(fuzz_make_seeds PRIVATE ${PICKPOSE_FUZZ_SANITIZERS})
target_link_options(fuzz_make_seeds PRIVATE ${PICKPOSE_FUZZ_SANITIZERS})
if(TARGET pickpose::learn)
  target_link_libraries(fuzz_make_seeds PRIVATE pickpose::learn)
  target_compile_definitions(fuzz_make_seeds PRIVATE PICKPOSE_FUZZ_HAS_LEARN=1)
endif()
