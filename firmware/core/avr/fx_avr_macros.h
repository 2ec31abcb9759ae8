// Macros shared by the AVR assembly files (core/avr/*.S): the signed 16 x 16 multiplies
// into 32-bit accumulators and the register save of a routine that uses them all.
// avr-gcc ABI: r18-r27, r30, r31 and r0 free; r2-r17, r28, r29 saved by PUSH_ALL; r1 is
// zero on return (the routines clear it).
#pragma once
#define ZERO r15                ; a register kept at 0 (r1 takes the products)

; acc (bytes 1-3) += the cross terms xh yl + yh xl of a signed 16 x 16 product (bytes 1, 2
; at a1, a2). mulsu leaves the sign of its 16-bit product in C: "sbc top, ZERO" extends it.
.macro CROSS_ADD a1, a2, a3, xl, xh, yl, yh
  mulsu \xh, \yl
  sbc   \a3, ZERO
  add   \a1, r0
  adc   \a2, r1
  adc   \a3, ZERO
  mulsu \yh, \xl
  sbc   \a3, ZERO
  add   \a1, r0
  adc   \a2, r1
  adc   \a3, ZERO
.endm

; acc += x y, x = xh:xl and y = yh:yl signed 16 bit (x and y in r16-r23), acc 32 bit.
; (The cross terms: CROSS_ADD.)
.macro MACC a0, a1, a2, a3, xl, xh, yl, yh
  muls  \xh, \yh
  add   \a2, r0
  adc   \a3, r1
  mul   \xl, \yl
  add   \a0, r0
  adc   \a1, r1
  adc   \a2, ZERO
  adc   \a3, ZERO
  CROSS_ADD \a1, \a2, \a3, \xl, \xh, \yl, \yh
.endm

; acc -= x y
.macro MSCC a0, a1, a2, a3, xl, xh, yl, yh
  muls  \xh, \yh
  sub   \a2, r0
  sbc   \a3, r1
  mul   \xl, \yl
  sub   \a0, r0
  sbc   \a1, r1
  sbc   \a2, ZERO
  sbc   \a3, ZERO
  mulsu \xh, \yl
  adc   \a3, ZERO
  sub   \a1, r0
  sbc   \a2, r1
  sbc   \a3, ZERO
  mulsu \yh, \xl
  adc   \a3, ZERO
  sub   \a1, r0
  sbc   \a2, r1
  sbc   \a3, ZERO
.endm

; acc = x y (signed 16 x 16), a0 even.
; the cross term of a square x^2, 2 xh xl 2^8, added to a1-a3: one multiply, doubled (its
; sign, bit 16 of the doubled product, is the C that rol leaves)
.macro SQ_CROSS a1, a2, a3, xl, xh
  mulsu \xh, \xl
  lsl   r0
  rol   r1
  sbc   \a3, ZERO
  add   \a1, r0
  adc   \a2, r1
  adc   \a3, ZERO
.endm

; a0-a3 += x^2 (MACC with both factors x, 4 cycles fewer)
.macro SQACC a0, a1, a2, a3, xl, xh
  muls  \xh, \xh
  add   \a2, r0
  adc   \a3, r1
  mul   \xl, \xl
  add   \a0, r0
  adc   \a1, r1
  adc   \a2, ZERO
  adc   \a3, ZERO
  SQ_CROSS \a1, \a2, \a3, \xl, \xh
.endm

; a0-a3 = x^2 (MULSS with both factors x)
.macro SQSS a0, a1, a2, a3, xl, xh
  muls  \xh, \xh
  movw  \a2, r0
  mul   \xl, \xl
  movw  \a0, r0
  SQ_CROSS \a1, \a2, \a3, \xl, \xh
.endm

.macro MULSS a0, a1, a2, a3, xl, xh, yl, yh
  muls  \xh, \yh
  movw  \a2, r0
  mul   \xl, \yl
  movw  \a0, r0
  CROSS_ADD \a1, \a2, \a3, \xl, \xh, \yl, \yh
.endm

; r2-r5 = the sum of the squares of the three int16 at Z+off (xl:xh, in r16-r23, the
; scratch)
.macro SUMSQ3_AT off, xl, xh
  ldd   \xl, Z+\off
  ldd   \xh, Z+\off+1
  SQSS  r2, r3, r4, r5, \xl, \xh
  ldd   \xl, Z+\off+2
  ldd   \xh, Z+\off+3
  SQACC r2, r3, r4, r5, \xl, \xh
  ldd   \xl, Z+\off+4
  ldd   \xh, Z+\off+5
  SQACC r2, r3, r4, r5, \xl, \xh
.endm

; acc = the three int16 at ptr (X or Z, advanced by 6) . (r16:r17, r18:r19, r20:r21);
; a0 even; clobbers r22, r23
.macro DOT3_AT ptr, a0, a1, a2, a3
  ld    r22, \ptr+
  ld    r23, \ptr+
  MULSS \a0, \a1, \a2, \a3, r16, r17, r22, r23
  ld    r22, \ptr+
  ld    r23, \ptr+
  MACC  \a0, \a1, \a2, \a3, r18, r19, r22, r23
  ld    r22, \ptr+
  ld    r23, \ptr+
  MACC  \a0, \a1, \a2, \a3, r20, r21, r22, r23
.endm

; a0-a3 <<= 1
.macro SHL32 a0, a1, a2, a3
  lsl   \a0
  rol   \a1
  rol   \a2
  rol   \a3
.endm

.macro PUSH_ALL
  push r2
  push r3
  push r4
  push r5
  push r6
  push r7
  push r8
  push r9
  push r10
  push r11
  push r12
  push r13
  push r14
  push r15
  push r16
  push r17
  push r28
  push r29
.endm

.macro POP_ALL
  pop r29
  pop r28
  pop r17
  pop r16
  pop r15
  pop r14
  pop r13
  pop r12
  pop r11
  pop r10
  pop r9
  pop r8
  pop r7
  pop r6
  pop r5
  pop r4
  pop r3
  pop r2
.endm
