/* Portable transcendental functions for the processor-in-the-loop hash (see pil_math.h).
 * Included twice by pil_math.c: T = double, F(name) = name; T = float, F(name) = name##f.
 * Only + - * /, comparisons, conversions to/from long and sqrt (correctly rounded by IEEE 754)
 * are used, in a fixed order, so every IEEE 754 machine computes the same bits. Accuracy: a few
 * ulp for the arguments the kernels use (|x| < 1e6 for cos); not a general-purpose libm. */

/* x = m 2^e with 1 <= m < 2 (x > 0, finite): exact scalings by 2. */
static T F(pil_split)(T x, long *e) {
  long k = 0;
  while (x >= (T)2) { x = x * (T)0.5; ++k; }
  while (x < (T)1) { x = x * (T)2; --k; }
  *e = k;
  return x;
}

static T F(pil_scale)(T x, long k) {
  while (k > 0) { x = x * (T)2; --k; }
  while (k < 0) { x = x * (T)0.5; ++k; }
  return x;
}

static T F(pil_round)(T x) {
  return (T)(long)(x < (T)0 ? x - (T)0.5 : x + (T)0.5);
}

T F(pil_log)(T x) {
  long e;
  T m, s, s2, term, sum;
  int n;
  if (!(x > (T)0)) {
    return x == (T)0 ? -(T)PIL_HUGE : (x - x) / (x - x);
  }
  if (x - x != (T)0) {
    return x;
  }
  m = F(pil_split)(x, &e);
  if (m > (T)1.41421356237309504880) { m = m * (T)0.5; ++e; }
  s = (m - (T)1) / (m + (T)1);            /* |s| <= 0.1716 */
  s2 = s * s;
  term = s;
  sum = (T)0;
  for (n = 0; n < PIL_LOG_TERMS; ++n) {   /* 2 atanh(s) = 2 (s + s^3/3 + s^5/5 + ...) */
    sum = sum + term / (T)(2 * n + 1);
    term = term * s2;
  }
  return (T)e * (T)PIL_LN2_HI + ((T)e * (T)PIL_LN2_LO + (T)2 * sum);
}

T F(pil_exp)(T x) {
  T k, r, term, sum;
  int n;
  if (x != x) {
    return x;
  }
  if (x > (T)PIL_EXP_MAX) {
    return (T)PIL_HUGE * (T)PIL_HUGE;
  }
  if (x < -(T)PIL_EXP_MAX) {
    return (T)0;
  }
  k = F(pil_round)(x / ((T)PIL_LN2_HI + (T)PIL_LN2_LO));
  r = (x - k * (T)PIL_LN2_HI) - k * (T)PIL_LN2_LO;   /* |r| <= 0.35 */
  term = (T)1;
  sum = (T)1;
  for (n = 1; n <= PIL_EXP_TERMS; ++n) {
    term = term * r / (T)n;
    sum = sum + term;
  }
  return F(pil_scale)(sum, (long)k);
}

T F(pil_pow)(T x, T y) {
  if (y == (T)0) {
    return (T)1;
  }
  if (x == (T)0) {
    return y > (T)0 ? (T)0 : (T)PIL_HUGE * (T)PIL_HUGE;
  }
  if (x < (T)0) {
    return (x - x) / (x - x) + (x - x);  /* NaN: the kernels only raise |x| */
  }
  return F(pil_exp)(y * F(pil_log)(x));
}

/* sin and cos of |r| <= pi/4 by their Taylor series. */
static T F(pil_sin_series)(T r) {
  T r2 = r * r, term = r, sum = (T)0;
  int n;
  for (n = 0; n < PIL_TRIG_TERMS; ++n) {
    sum = sum + term;
    term = -term * r2 / (T)((2 * n + 2) * (2 * n + 3));
  }
  return sum;
}

static T F(pil_cos_series)(T r) {
  T r2 = r * r, term = (T)1, sum = (T)0;
  int n;
  for (n = 0; n < PIL_TRIG_TERMS; ++n) {
    sum = sum + term;
    term = -term * r2 / (T)((2 * n + 1) * (2 * n + 2));
  }
  return sum;
}

T F(pil_cos)(T x) {
  T k, r;
  long q;
  if (x - x != (T)0) {
    return (x - x) / (x - x) + (x - x);
  }
  k = F(pil_round)(x * (T)0.63661977236758134308);   /* 2 / pi */
  r = ((x - k * (T)PIL_PIO2_1) - k * (T)PIL_PIO2_2) - k * (T)PIL_PIO2_3;
  q = (long)k % 4;
  if (q < 0) {
    q += 4;
  }
  switch (q) {
    case 0: return F(pil_cos_series)(r);
    case 1: return -F(pil_sin_series)(r);
    case 2: return -F(pil_cos_series)(r);
    default: return F(pil_sin_series)(r);
  }
}

/* asin of |z| <= 0.5 by its series: sum (2n)! / (4^n n!^2 (2n+1)) z^(2n+1). */
static T F(pil_asin_series)(T z) {
  T z2 = z * z, power = z, coef = (T)1, sum = (T)0;
  int n;
  for (n = 0; n < PIL_ASIN_TERMS; ++n) {
    sum = sum + coef * power / (T)(2 * n + 1);
    power = power * z2;
    coef = coef * (T)(2 * n + 1) / (T)(2 * n + 2);
  }
  return sum;
}

T F(pil_acos)(T x) {
  if (!(x >= -(T)1 && x <= (T)1)) {
    return (x - x) / (x - x) + (T)PIL_HUGE * (T)0;
  }
  if (x > (T)0.5) {
    return (T)2 * F(pil_asin_series)(F(sqrt)(((T)1 - x) * (T)0.5));
  }
  if (x < -(T)0.5) {
    return ((T)PIL_PI_HI - (T)2 * F(pil_asin_series)(F(sqrt)(((T)1 + x) * (T)0.5))) + (T)PIL_PI_LO;
  }
  return ((T)PIL_PIO2_HI - F(pil_asin_series)(x)) + (T)PIL_PIO2_LO;
}
