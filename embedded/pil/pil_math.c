/* Bit-reproducible cos, acos, pow (double and float) for the processor-in-the-loop hash.
 *
 * glibc (host) and newlib (target) round some cos/acos/pow results differently by an ulp, so a
 * hash over the kernels' outputs could not be equal with the platform libm. For the hash the
 * kernels are compiled with -include pil_math.h, which sends cos/acos/pow (and their float forms)
 * here: only IEEE 754 basic operations in a fixed order, so host and target must agree bit for
 * bit, and any difference is the compiler's, the FPU's or the soft-float library's. The run with
 * the platform libm is reported separately (ulp distance to CasADi's golden outputs). */
#include <math.h>
#define PIL_MATH_IMPL
#include "pil_math.h"

#define PIL_HUGE 1e300
#define PIL_LN2_HI 6.93147180369123816490e-01
#define PIL_LN2_LO 1.90821492927058770002e-10
#define PIL_EXP_MAX 709.0
#define PIL_PIO2_1 1.57079632673412561417e+00
#define PIL_PIO2_2 6.07710050630396597660e-11
#define PIL_PIO2_3 2.02226624879595063154e-21
#define PIL_PIO2_HI 1.57079632679489655800e+00
#define PIL_PIO2_LO 6.12323399573676603587e-17
#define PIL_PI_HI 3.14159265358979311600e+00
#define PIL_PI_LO 1.22464679914735317720e-16
#define PIL_LOG_TERMS 12
#define PIL_EXP_TERMS 20
#define PIL_TRIG_TERMS 12
#define PIL_ASIN_TERMS 32

#define T double
#define F(name) name
#include "pil_math.inc"
#undef T
#undef F

#undef PIL_HUGE
#undef PIL_LN2_HI
#undef PIL_LN2_LO
#undef PIL_EXP_MAX
#undef PIL_PIO2_1
#undef PIL_PIO2_2
#undef PIL_PIO2_3
#undef PIL_PIO2_HI
#undef PIL_PIO2_LO
#undef PIL_PI_HI
#undef PIL_PI_LO
#undef PIL_LOG_TERMS
#undef PIL_EXP_TERMS
#undef PIL_TRIG_TERMS
#undef PIL_ASIN_TERMS
/* float: constants as float literals, so the float image has no double operation */
#define PIL_HUGE 1e30f
#define PIL_LN2_HI 6.9313812256e-01f
#define PIL_LN2_LO 9.0580006145e-06f
#define PIL_EXP_MAX 88.0f
#define PIL_PIO2_1 1.5707855225e+00f
#define PIL_PIO2_2 1.0804334124e-05f
#define PIL_PIO2_3 0.0f
#define PIL_PIO2_HI 1.5707963705e+00f
#define PIL_PIO2_LO -4.3711388287e-08f
#define PIL_PI_HI 3.1415927410e+00f
#define PIL_PI_LO -8.7422776573e-08f
#define PIL_LOG_TERMS 7
#define PIL_EXP_TERMS 11
#define PIL_TRIG_TERMS 7
#define PIL_ASIN_TERMS 16

#define T float
#define F(name) name##f
#include "pil_math.inc"
#undef T
#undef F
