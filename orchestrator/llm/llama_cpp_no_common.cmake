# Read by llama.cpp's build right after its project() call, through
# CMAKE_PROJECT_llama.cpp_INCLUDE in CMAKE_ARGS (the local extra's install command).
# llama-cpp-python forces llama.cpp's common library on, but nothing it ships links it (it
# ships libllama and libggml only), and the library is about half of the build.
set(LLAMA_BUILD_COMMON OFF CACHE BOOL "llama: build common utils library" FORCE)
