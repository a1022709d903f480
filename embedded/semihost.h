/* ARM semihosting for the processor-in-the-loop images (see semihost.c). */
#ifndef ELSYNC_SEMIHOST_H
#define ELSYNC_SEMIHOST_H

void semihost_write0(const char *text);
void semihost_exit(int status);

#endif
