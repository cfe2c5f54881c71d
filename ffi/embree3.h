// bindgen input for Debian 12's Embree 3.13 (`libembree-dev`).
#include <embree3/rtcore.h>
