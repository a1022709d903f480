/* Forced include (-include pil_math.h) of the kernels in the hash builds of the
 * processor-in-the-loop harness: cos, acos, pow and their float forms go to pil_math.c. */
#ifndef PIL_MATH_H
#define PIL_MATH_H

#include <math.h>

double pil_cos(double x);
double pil_acos(double x);
double pil_pow(double x, double y);
double pil_exp(double x);
double pil_log(double x);
float pil_cosf(float x);
float pil_acosf(float x);
float pil_powf(float x, float y);
float pil_expf(float x);
float pil_logf(float x);

#ifndef PIL_MATH_IMPL
#define cos pil_cos
#define acos pil_acos
#define pow pil_pow
#define cosf pil_cosf
#define acosf pil_acosf
#define powf pil_powf
#endif

#endif
