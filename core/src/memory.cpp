#include "otoc/memory.hpp"

#include <malloc.h>

namespace otoc {

void keep_freed_memory() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 64 << 20);
}

}  // namespace otoc
