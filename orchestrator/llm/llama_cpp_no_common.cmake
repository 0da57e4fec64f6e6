# Read by llama.cpp's build right after its project() call, through
# CMAKE_PROJECT_llama.cpp_INCLUDE in CMAKE_ARGS (the local extra's install command).
# llama-cpp-python turns on llama.cpp's common library, which only the multimodal library
# (LLAVA_BUILD) and llama.cpp's own tools link; with LLAVA_BUILD=OFF nothing loads it, and
# it is about half of the build.
set(LLAMA_BUILD_COMMON OFF CACHE BOOL "llama: build common utils library" FORCE)
