/* ARM semihosting for the processor-in-the-loop images (see semihost.c). */
#ifndef ELSYNC_SEMIHOST_H
#define ELSYNC_SEMIHOST_H

void semihost_write0(const char *text);
/* Host files: a handle or -1; mode 1 "rb", 5 "wb". */
int semihost_open(const char *name, int mode);
/* 0: bytes read in full; 1: end of file before any byte; -1: error or a partial frame. */
int semihost_read(int fd, void *dst, unsigned bytes);
/* 0: bytes written in full; -1 otherwise. */
int semihost_write(int fd, const void *src, unsigned bytes);
void semihost_exit(int status);

#endif
