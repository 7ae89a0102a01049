/* The firmware has no heap: anything that reaches malloc through newlib fails instead of growing
   into the stack. The remaining newlib hooks come from nosys.specs. */
#include <errno.h>
#include <stddef.h>

void* _sbrk(ptrdiff_t increment) {
  (void)increment;
  errno = ENOMEM;
  return (void*)-1;
}

int main(void);
void rams_call_main(void) { (void)main(); }
