; AVR assembly of calibration_apply (core/calibration.cpp): the same integers, the C++ is
; the definition (the host runs it; tests/test_twin.py compares the two bit for bit).
;
;   v = sat16(accel - accel_offset);  accel = sat16((8192 + Ma v) >> 14)
;   gyro = sat16(gyro - gyro_bias - (has_gsens ? (32768 + Gs accel) >> 16 : 0))
;   v = sat16(mag - mag_offset);      mag = sat16((8192 + Mm v) >> 14)
;
; About 800 cycles against 2,200 for the C++ (dot3 calls, 32-bit sat16 calls).

#include "core/avr/calibration_avr.h"
#include "core/avr/fx_avr_macros.h"

; lo:hi = sat16(int16 at Y+off - int16 at Z+off). Clobbers r22, r23.
.macro SUB_SAT lo, hi, off
  ldd   \lo, Y+\off
  ldd   \hi, Y+\off+1
  ldd   r22, Z+\off
  ldd   r23, Z+\off+1
  sub   \lo, r22
  sbc   \hi, r23
  brvc  1f
  ldi   \lo, 0xFF               ; overflow: the true sign is the opposite of N
  ldi   \hi, 0x7F
  brmi  1f
  ldi   \lo, 0x00
  ldi   \hi, 0x80
1:
.endm

; r24:r25 = sat16((8192 + row . v) >> 14), row at X (advanced by 6), v in r16-r21 (mul_q14)
.type q14_row, @function
q14_row:
  DOT3_AT X, r2, r3, r4, r5
  ldi   r24, 0x20               ; + 8192
  add   r3, r24
  adc   r4, ZERO
  adc   r5, ZERO
  mov   r24, r5                 ; >> 14 fits int16 when bits 31..29 agree
  andi  r24, 0xE0
  breq  2f
  cpi   r24, 0xE0
  breq  2f
  ldi   r24, 0xFF
  ldi   r25, 0x7F
  sbrs  r5, 7
  ret
  ldi   r24, 0x00
  ldi   r25, 0x80
  ret
2:
  lsl   r3                      ; bits 29..14 into r5:r4
  rol   r4
  rol   r5
  lsl   r3
  rol   r4
  rol   r5
  movw  r24, r4
  ret
.size q14_row, .-q14_row

; The vector at Y (in place): sat16(vec - offsets at Z), then times the Q14 matrix at X.
.type cal_vec, @function
cal_vec:
  SUB_SAT r16, r17, 0
  SUB_SAT r18, r19, 2
  SUB_SAT r20, r21, 4
  rcall q14_row
  st    Y+, r24
  st    Y+, r25
  rcall q14_row
  st    Y+, r24
  st    Y+, r25
  rcall q14_row
  st    Y+, r24
  st    Y+, r25
  ret
.size cal_vec, .-cal_vec

; gyro[i] = sat16(gyro[i] - gyro_bias[i] - g-sensitivity term): Y = &gyro[i], Z =
; &gyro_bias[i] (both advanced by 2), X = row i of gsens_q16 (advanced by 6), the calibrated
; accelerometer in r16-r21, has_gsens in r14. g in r26:r27:r24 (24 bit).
.type gyro_row, @function
gyro_row:
  ld    r22, Z+
  ld    r23, Z+
  ldd   r26, Y+0
  ldd   r27, Y+1
  clr   r24
  sbrc  r27, 7
  com   r24
  sub   r26, r22
  sbc   r27, r23
  sbc   r24, ZERO
  sbrc  r23, 7
  inc   r24                     ; - bias, sign-extended
  tst   r14
  brne  3f
  rjmp  1f                      ; (no g-sensitivity)
3:
  movw  r2, r26                 ; (X is needed for the row)
  movw  r26, r12
  DOT3_AT X, r6, r7, r8, r9
  movw  r12, r26
  movw  r26, r2
  ldi   r25, 0x80               ; hi16(32768 + Gs accel) = r9:r8
  add   r7, r25
  adc   r8, ZERO
  adc   r9, ZERO
  sub   r26, r8
  sbc   r27, r9
  sbc   r24, ZERO
  sbrc  r9, 7
  inc   r24
1:
  mov   r25, r27                ; sat16: fits when r24 is the sign extension of r27
  lsl   r25
  sbc   r25, r25
  cp    r25, r24
  breq  2f
  ldi   r26, 0xFF
  ldi   r27, 0x7F
  sbrs  r24, 7
  rjmp  2f
  ldi   r26, 0x00
  ldi   r27, 0x80
2:
  st    Y+, r26
  st    Y+, r27
  ret
.size gyro_row, .-gyro_row

; void fx_avr_calibrate(const Calibration* c, const CalibrationCounts* k, int16_t accel[3],
;                       int16_t gyro[3]): calibration_apply but for the field
;                       (fx_avr_calibrate_field)
.global fx_avr_calibrate
.type fx_avr_calibrate, @function
fx_avr_calibrate:
  PUSH_ALL
  clr   ZERO
  movw  r6, r24                 ; c
  movw  r8, r22                 ; k
  movw  r10, r20                ; accel
  movw  r12, r18                ; gyro
  ; the accelerometer
  movw  r28, r10
  movw  r30, r8
  adiw  r30, K_AOFF
  movw  r26, r6
  adiw  r26, C_ACCEL_M
  rcall cal_vec
  ; the gyro, with the calibrated accelerometer
  movw  r28, r10
  ld    r16, Y+
  ld    r17, Y+
  ld    r18, Y+
  ld    r19, Y+
  ld    r20, Y+
  ld    r21, Y+
  movw  r28, r12                ; Y = gyro
  movw  r30, r8                 ; Z = k
  ldd   r14, Z+K_HAS_GSENS
  movw  r12, r30
  ldi   r24, K_GSENS
  add   r12, r24
  adc   r13, ZERO               ; the gsens rows (r12:r13, X in turn)
  rcall gyro_row
  rcall gyro_row
  rcall gyro_row
  clr   r1
  POP_ALL
  ret
.size fx_avr_calibrate, .-fx_avr_calibrate

; void fx_avr_calibrate_field(const Calibration* c, const CalibrationCounts* k,
;                             int16_t mag[3]): calibration_apply_field
.global fx_avr_calibrate_field
.type fx_avr_calibrate_field, @function
fx_avr_calibrate_field:
  PUSH_ALL
  clr   ZERO
  movw  r28, r20                ; Y = mag
  movw  r30, r22
  adiw  r30, K_MOFF             ; Z = mag_offset
  movw  r26, r24
  adiw  r26, C_MAG_M            ; X = the soft-iron matrix
  rcall cal_vec
  clr   r1
  POP_ALL
  ret
.size fx_avr_calibrate_field, .-fx_avr_calibrate_field

; void fx_avr_calibrate_body(const Calibration* c, const CalibrationCounts* k,
;                            const uint8_t* accel_be, const uint8_t* gyro_be, int16_t accel[3],
;                            int16_t gyro[3]): calibration_apply_body, the MPU-9250's
; big-endian counts copied little-endian into accel and gyro, calibrated there by
; fx_avr_calibrate, then in body axes (core/axes.h: y and z negated, -32768 to 32767). ~70
; cycles around fx_avr_calibrate, where the C++ parse, copy and remaps took ~240.
.global fx_avr_calibrate_body
.type fx_avr_calibrate_body, @function
fx_avr_calibrate_body:
  push  r14
  push  r15
  push  r16
  push  r17
  movw  r26, r20
  movw  r30, r16
  rcall .Lswap3                 ; accel_be -> accel
  movw  r26, r18
  movw  r30, r14
  rcall .Lswap3                 ; gyro_be -> gyro
  movw  r20, r16
  movw  r18, r14
  rcall fx_avr_calibrate        ; (r14-r17 kept)
  movw  r30, r16
  rcall .Lneg_yz
  movw  r30, r14
  rcall .Lneg_yz
  pop   r17
  pop   r16
  pop   r15
  pop   r14
  ret

.Lswap3:                        ; three big-endian int16 at X to little-endian at Z
  ld    r0, X+
  std   Z+1, r0
  ld    r0, X+
  st    Z, r0
  ld    r0, X+
  std   Z+3, r0
  ld    r0, X+
  std   Z+2, r0
  ld    r0, X+
  std   Z+5, r0
  ld    r0, X+
  std   Z+4, r0
  ret

.Lneg_yz:                       ; v[1] and v[2] of the vector at Z negated (axes_neg)
  adiw  r30, 2
  rcall 1f                      ; v[1], then on into v[2]
1:
  ld    r22, Z
  ldd   r23, Z+1
  com   r23
  neg   r22
  sbci  r23, 0xFF               ; V: the value was -32768
  brvc  2f
  ldi   r22, 0xFF
  ldi   r23, 0x7F
2:
  st    Z+, r22
  st    Z+, r23
  ret
.size fx_avr_calibrate_body, .-fx_avr_calibrate_body
