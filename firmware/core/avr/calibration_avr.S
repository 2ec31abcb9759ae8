; AVR assembly of calibration_apply and calibration_apply_body (core/calibration.cpp): the
; same integers, the C++ is the definition (the host runs it; tests/test_twin.py compares
; the two bit for bit).
;
;   v = sat16(accel - accel_offset);  accel = sat16((8192 + Ma v) >> 14)
;   gyro = sat16(gyro - gyro_bias - (has_gsens ? (32768 + Gs accel) >> 16 : 0))
;   v = sat16(mag - mag_offset);      mag = sat16((8192 + Mm v) >> 14)
;
; The sample's accelerometer and gyro (fx_avr_calibrate_body) take the MPU-9250's
; big-endian counts and give body axes: ~550 cycles at 1 kHz on the Uno, where the C++
; parse and remaps around the chip-axis assembly took ~775 (and the C++ of all of it
; ~2,400).

#include "core/avr/calibration_avr.h"
#include "core/avr/fx_avr_macros.h"

; lo:hi = sat16(lo:hi - r22:r23)
.macro SAT_SUB lo, hi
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

; lo:hi = sat16(int16 at Y+off - int16 at Z+off). Clobbers r22, r23.
.macro SUB_SAT lo, hi, off
  ldd   \lo, Y+\off
  ldd   \hi, Y+\off+1
  ldd   r22, Z+\off
  ldd   r23, Z+\off+1
  SAT_SUB \lo, \hi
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

;   ld lo, hi = sat16(lo:hi - the int16 at Y+off). Clobbers r22, r23.
.macro SUB_SAT_R lo, hi, off
  ldd   r22, Y+\off
  ldd   r23, Y+\off+1
  SAT_SUB \lo, \hi
.endm

; void fx_avr_calibrate_body(const Calibration* c, const CalibrationCounts* k,
;                            const uint8_t* accel_be, const uint8_t* gyro_be, int16_t accel[3],
;                            int16_t gyro[3]): calibration_apply_body. T set: body axes.
; fx_avr_calibrate_chip: the same steps in chip axes (T clear), calibration_apply's.
.global fx_avr_calibrate_body
.type fx_avr_calibrate_body, @function
fx_avr_calibrate_body:
  set
  rjmp  1f
.global fx_avr_calibrate_chip
fx_avr_calibrate_chip:
  clt
1:
  PUSH_ALL
  movw  r28, r22                ; Y = k
  movw  r10, r16                ; accel
  movw  r12, r14                ; gyro
  clr   ZERO
  movw  r30, r18                ; Z = gyro_be (kept through the accelerometer)
  movw  r26, r20                ; X = accel_be
  ld    r17, X+                 ; v = accel - accel_offset, saturated
  ld    r16, X+
  ld    r19, X+
  ld    r18, X+
  ld    r21, X+
  ld    r20, X+
  SUB_SAT_R r16, r17, K_AOFF
  SUB_SAT_R r18, r19, K_AOFF+2
  SUB_SAT_R r20, r21, K_AOFF+4
  movw  r26, r24
  adiw  r26, C_ACCEL_M          ; X = Ma
  rcall q14_row
  movw  r6, r24
  rcall q14_row
  movw  r8, r24
  rcall q14_row
  movw  r20, r24                ; the calibrated accelerometer (chip axes), for Gs
  movw  r18, r8
  movw  r16, r6
  movw  r26, r10                ; X = accel
  st    X+, r16
  st    X+, r17
  movw  r24, r18
  rcall .Lput_axis
  movw  r24, r20
  rcall .Lput_axis
  ; the gyro: its counts into r2:r3, r4:r5, r10:r11 (Z is then the g-sensitivity rows)
  ld    r3, Z+
  ld    r2, Z+
  ld    r5, Z+
  ld    r4, Z+
  ld    r11, Z+
  ld    r10, Z+
  ldd   r14, Y+K_HAS_GSENS
  movw  r30, r28
  adiw  r30, K_GSENS
  adiw  r28, K_GBIAS            ; Y = gyro_bias
  movw  r26, r12                ; X = gyro
  movw  r24, r2
  rcall .Lgyro_axis
  st    X+, r24
  st    X+, r25
  movw  r24, r4
  rcall .Lgyro_axis
  rcall .Lput_axis
  movw  r24, r10
  rcall .Lgyro_axis
  rcall .Lput_axis
  clr   r1
  POP_ALL
  ret

; r24:r25 at X (advanced by 2), negated first in body axes (T; core/axes.h's axes_neg:
; -32768 gives 32767)
.Lput_axis:
  brtc  1f
  com   r25
  neg   r24
  sbci  r25, 0xFF               ; V: it was -32768
  brvc  1f
  ldi   r24, 0xFF
  ldi   r25, 0x7F
1:
  st    X+, r24
  st    X+, r25
  ret

; r24:r25 = sat16(r24:r25 - the bias at Y - (has_gsens, r14 ? the g-sensitivity term of
; the row at Z : 0)); Y advanced by 2, Z by 6 (with has_gsens). The accelerometer in
; r16-r21; g in r12:r24:r25 (24 bit). Clobbers r6-r9, r22, r23.
.Lgyro_axis:
  ld    r22, Y+
  ld    r23, Y+
  clr   r12
  sbrc  r25, 7
  com   r12
  sub   r24, r22
  sbc   r25, r23
  sbc   r12, ZERO
  sbrc  r23, 7
  inc   r12                     ; - bias, sign-extended
  tst   r14
  brne  3f
  rjmp  1f                      ; (no g-sensitivity)
3:
  DOT3_AT Z, r6, r7, r8, r9
  ldi   r22, 0x80               ; hi16(32768 + Gs accel) = r9:r8
  add   r7, r22
  adc   r8, ZERO
  adc   r9, ZERO
  sub   r24, r8
  sbc   r25, r9
  sbc   r12, ZERO
  sbrc  r9, 7
  inc   r12
1:
  mov   r22, r25                ; sat16: fits when r12 is the sign extension of r25
  lsl   r22
  sbc   r22, r22
  cp    r22, r12
  breq  2f
  ldi   r24, 0xFF
  ldi   r25, 0x7F
  sbrs  r12, 7
  ret
  ldi   r24, 0x00
  ldi   r25, 0x80
2:
  ret
.size fx_avr_calibrate_body, .-fx_avr_calibrate_body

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
