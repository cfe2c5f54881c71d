// bindgen input for Embree 4 (system headers, or our copy in ffi/include/embree4).
#include <embree4/rtcore.h>
