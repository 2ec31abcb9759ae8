; AVR assembly of the fixed-point filter's per-sample kernels (core/ahrs_fx.cpp).
;
; Each routine here computes exactly what the portable C++ beside its call site in
; core/ahrs_fx.cpp computes: same integer operations, same roundings, same saturations.
; The C++ is the definition (the host twin runs it); tests/test_twin.py checks the two bit
; for bit on 10,000 samples with extreme inputs and on edge cases. Structure offsets are
; checked by static_asserts in ahrs_fx.cpp.
;
; avr-gcc ABI: arguments in r24:r25, r22:r23, ...; r18-r27, r30, r31 and r0 free;
; r2-r17, r28, r29 saved here; r1 is zero on return.

#include "core/avr/ahrs_fx_avr.h"

#include "core/avr/fx_avr_macros.h"

; a0-a3 >>= 8 (arithmetic)
.macro SHR8 a0, a1, a2, a3
  mov   \a0, \a1
  mov   \a1, \a2
  mov   \a2, \a3
  lsl   \a3
  sbc   \a3, \a3
.endm
.macro ASR32 a0, a1, a2, a3
  asr   \a3
  ror   \a2
  ror   \a1
  ror   \a0
.endm

; the four int32 a, b, c, d >>= 8 floor(n / 8) (arithmetic), n a register in r16-r31 left
; holding n mod 8
.macro SHR_FOUR_BYTES n, a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3, d0, d1, d2, d3
81:
  cpi   \n, 8
  brlo  82f
  SHR8  \a0, \a1, \a2, \a3
  SHR8  \b0, \b1, \b2, \b3
  SHR8  \c0, \c1, \c2, \c3
  SHR8  \d0, \d1, \d2, \d3
  subi  \n, 8
  rjmp  81b
82:
.endm

; the four int32 a, b, c, d >>= n (arithmetic) a bit at a time, n a register (consumed)
.macro SHR_FOUR_BITS n, a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3, d0, d1, d2, d3
84:
  tst   \n
  breq  83f
  ASR32 \a0, \a1, \a2, \a3
  ASR32 \b0, \b1, \b2, \b3
  ASR32 \c0, \c1, \c2, \c3
  ASR32 \d0, \d1, \d2, \d3
  dec   \n
  rjmp  84b
83:
.endm

; the four int32 a, b, c, d >>= n (arithmetic), n a register in r16-r31 (consumed):
; whole bytes first, then bits
.macro SHR_FOUR n, a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3, d0, d1, d2, d3
  SHR_FOUR_BYTES \n, \a0, \a1, \a2, \a3, \b0, \b1, \b2, \b3, \c0, \c1, \c2, \c3, \d0, \d1, \d2, \d3
  SHR_FOUR_BITS \n, \a0, \a1, \a2, \a3, \b0, \b1, \b2, \b3, \c0, \c1, \c2, \c3, \d0, \d1, \d2, \d3
.endm

; acc = the OR of the six bytes at Z+off (Z flag: an int16[3] that is all zero)
.macro ANY3W acc, tmp, off
  ldd   \acc, Z+\off
  ldd   \tmp, Z+\off+1
  or    \acc, \tmp
  ldd   \tmp, Z+\off+2
  or    \acc, \tmp
  ldd   \tmp, Z+\off+3
  or    \acc, \tmp
  ldd   \tmp, Z+\off+4
  or    \acc, \tmp
  ldd   \tmp, Z+\off+5
  or    \acc, \tmp
.endm

; four int16 (lo, hi pairs) <<= 1
.macro SHL_WORDS a0, a1, b0, b1, c0, c1, d0, d1
  lsl   \a0
  rol   \a1
  lsl   \b0
  rol   \b1
  lsl   \c0
  rol   \c1
  lsl   \d0
  rol   \d1
.endm



; The register save of the C-callable cold kernels below (fx_avr_renorm, fx_avr_rotation,
; fx_avr_unit_n, fx_avr_unit3): PUSH_ALL's and POP_ALL's bytes once. `rcall fx_save_all`
; pushes r2-r17, r28, r29 and returns to the caller (clobbers r0, r30, r31); the caller
; ends with `rjmp fx_restore_all`, which pops them and returns from it.
.type fx_save_all, @function
fx_save_all:
#if defined(__AVR_3_BYTE_PC__)
  pop   r0                      ; (the return address's third byte: 0, code below 128 KB)
#endif
  pop   r31
  pop   r30
  PUSH_ALL
  ijmp
.size fx_save_all, .-fx_save_all
.type fx_restore_all, @function
fx_restore_all:
  POP_ALL
  ret
.size fx_restore_all, .-fx_restore_all

; q30_to_q15's first steps on v in r24-r27: v + 0x4000 (as v - 0xFFFFC000), to `sat` on
; signed overflow, else bits 30..15 into r27:r26 and bit 31 into C, to `sat` when they
; do not fit int16: when bits 31 and 30 differ, since ROL sets V = N xor C. Either way
; S (N xor V) is then the sign of the result, the saturation's (q15_sat).
.macro Q15_HEAD sat
  Q15_STEPS \sat
  brvs  \sat
.endm
; r26:r27 = q30_to_q15(r24-r27), q15_sat's saturation called where it is needed (the
; rounding in line). Clobbers r24, r25.
.macro Q15_R26
  Q15_STEPS 88f
  brvc  89f
88:
  rcall q15_sat
  movw  r26, r24
89:
.endm
; (the steps before the last test: V set when they do not fit)
.macro Q15_STEPS sat
  subi  r25, 0xC0
  sbci  r26, 0xFF
  sbci  r27, 0xFF
  brvs  \sat
  lsl   r25
  rol   r26
  rol   r27
.endm

; From the int32 q in a0-a3: h = hi16(q + 0x8000) into r16:r17, l = its low word into
; r18:r19; n28 (r20-r23) += h h, hl (r29-r31, 24 bits) += h l8, l8 = l's high byte (or
; = with FIRST). Clobbers r14.
.macro SPLIT a0, a1, a2, a3, first
  movw  r18, \a0
  movw  r16, \a2
  mov   r14, \a1
  lsl   r14                     ; bit 15 of q: the carry of + 0x8000 into h
  adc   r16, ZERO
  adc   r17, ZERO
.if \first
  SQSS  r20, r21, r22, r23, r16, r17
  muls  r17, r19                ; h_hi l8
  movw  r30, r0
  clr   r29
.else
  SQACC r20, r21, r22, r23, r16, r17
  muls  r17, r19
  add   r30, r0
  adc   r31, r1
.endif
  mulsu r19, r16                ; l8 h_lo: C its sign
  sbc   r31, ZERO
  add   r29, r0
  adc   r30, r1
  adc   r31, ZERO
.endm

; The int32 at Y += (h c + 0x80) >> 8, h in r16:r17, c in r18:r19, and its q30_to_q15 to
; Z+ (the state's q_q15). Clobbers r2-r5, r20, r24-r27.
.type correct_q, @function
correct_q:
  MULSS r2, r3, r4, r5, r16, r17, r18, r19
  clr   r20
  sbrc  r5, 7
  com   r20             ; the sign byte of P >> 8
  lsl   r2              ; (P + 0x80) >> 8 = (P >> 8) + bit 7 of P, that bit the carry in
  ld    r24, Y
  adc   r24, r3
  st    Y, r24
  ldd   r25, Y+1
  adc   r25, r4
  std   Y+1, r25
  ldd   r26, Y+2
  adc   r26, r5
  std   Y+2, r26
  ldd   r27, Y+3
  adc   r27, r20
  std   Y+3, r27
  Q15_R26
  st    Z+, r26
  st    Z+, r27
  ret
.size correct_q, .-correct_q

; d = the sign byte of the int32 whose top byte is t (0x00 or 0xFF)
.macro SIGN_BYTE d, t
  clr   \d
  sbrc  \t, 7
  com   \d
.endm
; the 40-bit a0..a3:e <<= 1
.macro SHL40 a0, a1, a2, a3, e
  lsl   \a0
  rol   \a1
  rol   \a2
  rol   \a3
  rol   \e
.endm
; a0..a3 = the 40-bit a0..a3:e >> 8
.macro DROP_LOW a0, a1, a2, a3, e
  mov   \a0, \a1
  mov   \a1, \a2
  mov   \a2, \a3
  mov   \a3, \e
.endm

; the four int32 a, b, c, d >>= k for k in 5..7 (arithmetic), as << (8 - k) into the sign
; bytes ea..ed and the low byte dropped; n (r16-r31) holds k - 8 and is consumed
.macro SHL_DROP_FOUR n, a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3, d0, d1, d2, d3, ea, eb, ec, ed
  SIGN_BYTE \ea, \a3
  SIGN_BYTE \eb, \b3
  SIGN_BYTE \ec, \c3
  SIGN_BYTE \ed, \d3
86:
  SHL40 \a0, \a1, \a2, \a3, \ea
  SHL40 \b0, \b1, \b2, \b3, \eb
  SHL40 \c0, \c1, \c2, \c3, \ec
  SHL40 \d0, \d1, \d2, \d3, \ed
  inc   \n
  brne  86b
  DROP_LOW \a0, \a1, \a2, \a3, \ea
  DROP_LOW \b0, \b1, \b2, \b3, \eb
  DROP_LOW \c0, \c1, \c2, \c3, \ec
  DROP_LOW \d0, \d1, \d2, \d3, \ed
.endm

; acc op= (r16:r17) p[off / 2] (Z = k)
.macro PTERM op, a0, a1, a2, a3, off
  ldd   r18, Z+K_P+\off
  ldd   r19, Z+K_P+\off+1
  \op  \a0, \a1, \a2, \a3, r16, r17, r18, r19
.endm

; a0-a3 += out_round (r16-r19)
.macro ADD_ROUND a0, a1, a2, a3
  add   \a0, r16
  adc   \a1, r17
  adc   \a2, r18
  adc   \a3, r19
.endm
; the int32 at Y+off += a0-a3
; the int32 at Y+off += a0-a3, the sum left in a0-a3 too
.macro ADD_Q a0, a1, a2, a3, off
  ldd   r0, Y+\off
  add   \a0, r0
  std   Y+\off, \a0
  ldd   r0, Y+\off+1
  adc   \a1, r0
  std   Y+\off+1, \a1
  ldd   r0, Y+\off+2
  adc   \a2, r0
  std   Y+\off+2, \a2
  ldd   r0, Y+\off+3
  adc   \a3, r0
  std   Y+\off+3, \a3
.endm

; a0-a3 = (a0-a3 + 8) >> 4 (arithmetic): ((a >> 3) + 1) >> 1, the last bit out the carry in
.macro SHR4_ROUND a0, a1, a2, a3
  ASR32 \a0, \a1, \a2, \a3
  ASR32 \a0, \a1, \a2, \a3
  ASR32 \a0, \a1, \a2, \a3
  ASR32 \a0, \a1, \a2, \a3
  adc   \a0, ZERO
  adc   \a1, ZERO
  adc   \a2, ZERO
  adc   \a3, ZERO
.endm

; Y+S_Q15+off = q30_to_q15(r24-r27)
.macro Q15_ST off
  Q15_R26
  std   Y+S_Q15+\off, r26
  std   Y+S_Q15+\off+1, r27
.endm

; integrate_body (s r24:r25, k r22:r23, the dt constants r20:r21; T set when ni_body has
; normalised p) -> r24
; (42) q <- q + q (x) p (q's Q15 copy s->q_q15, p k->p), shifted to Q30, then with T the
; Q15 copy of q alone, else the small-step renormalisation of normalize_q's first pass,
; which makes s->q_q15 anew. Returns 1 (without renormalising) when |q|^2 - 1 is too
; large for it: the caller then runs normalize_q.
; the same for the int32 in a0-a3 (a low register quad, a2 even), with r16 = 0x40
.macro Q15_ST_LO a1, a2, a3, off
  add   \a1, r16               ; + 0x4000
  adc   \a2, ZERO
  adc   \a3, ZERO
  brvs  78f
  lsl   \a1
  rol   \a2
  rol   \a3
  brvc  79f
78:
  rcall q15_sat
  movw  \a2, r24
79:
  std   Y+S_Q15+\off, \a2
  std   Y+S_Q15+\off+1, \a3
.endm

.type integrate_body, @function
integrate_body:
  movw  r28, r24                ; Y = s
  movw  r30, r22                ; Z = k
  push  r20                     ; the dt constants, for after the products
  push  r21
  clr   ZERO
  ; acc0 r2-r5 (w'), acc1 r6-r9 (x'), acc2 r10-r13 (y'), acc3 r24-r27 (z');
  ; p2 and p3 stay in r20:r21 and r22:r23, p0 and p1 are loaded for each product
  ldd   r20, Z+K_P+4
  ldd   r21, Z+K_P+5
  ldd   r22, Z+K_P+6
  ldd   r23, Z+K_P+7
  ; w
  ldd   r16, Y+S_Q15+0
  ldd   r17, Y+S_Q15+1
  PTERM MULSS, r2, r3, r4, r5, 0         ; w' = w p0
  PTERM MULSS, r6, r7, r8, r9, 2         ; x' = w p1
  MULSS r10, r11, r12, r13, r16, r17, r20, r21    ; y' = w p2
  MULSS r24, r25, r26, r27, r16, r17, r22, r23    ; z' = w p3
  ; x
  ldd   r16, Y+S_Q15+2
  ldd   r17, Y+S_Q15+3
  PTERM MACC, r6, r7, r8, r9, 0          ; x' += x p0
  PTERM MSCC, r2, r3, r4, r5, 2          ; w' -= x p1
  MACC  r24, r25, r26, r27, r16, r17, r20, r21    ; z' += x p2
  MSCC  r10, r11, r12, r13, r16, r17, r22, r23    ; y' -= x p3
  ; y
  ldd   r16, Y+S_Q15+4
  ldd   r17, Y+S_Q15+5
  PTERM MACC, r10, r11, r12, r13, 0      ; y' += y p0
  PTERM MSCC, r24, r25, r26, r27, 2      ; z' -= y p1
  MSCC  r2, r3, r4, r5, r16, r17, r20, r21        ; w' -= y p2
  MACC  r6, r7, r8, r9, r16, r17, r22, r23        ; x' += y p3
  ; z
  ldd   r16, Y+S_Q15+6
  ldd   r17, Y+S_Q15+7
  PTERM MACC, r24, r25, r26, r27, 0      ; z' += z p0
  PTERM MACC, r10, r11, r12, r13, 2      ; y' += z p1
  MSCC  r6, r7, r8, r9, r16, r17, r20, r21        ; x' -= z p2
  MSCC  r2, r3, r4, r5, r16, r17, r22, r23        ; w' -= z p3
  ; to Q30 and into the state: each (acc + out_round) >> out_shift, or acc * 2 when
  ; out_shift < 0 (all four shifted together)
  pop   r31                     ; Z = the dt constants
  pop   r30
  ldd   r20, Z+D_OUT_SHIFT
  tst   r20
  brpl  1f
  SHL32 r2, r3, r4, r5
  SHL32 r6, r7, r8, r9
  SHL32 r10, r11, r12, r13
  SHL32 r24, r25, r26, r27
  rjmp  4f
1:
  cpi   r20, 4
  breq  3f
  rjmp  2f
3:
  ; out_shift 4 (100 Hz at the default ranges): (acc + 8) >> 4 as three steps in line,
  ; then the fourth with the bit it shifts out added back (the same integers)
  SHR4_ROUND r2, r3, r4, r5
  SHR4_ROUND r6, r7, r8, r9
  SHR4_ROUND r10, r11, r12, r13
  SHR4_ROUND r24, r25, r26, r27
  rjmp  4f
2:
  ldd   r16, Z+D_OUT_ROUND+0
  ldd   r17, Z+D_OUT_ROUND+1
  ldd   r18, Z+D_OUT_ROUND+2
  ldd   r19, Z+D_OUT_ROUND+3
  ADD_ROUND r2, r3, r4, r5
  ADD_ROUND r6, r7, r8, r9
  ADD_ROUND r10, r11, r12, r13
  ADD_ROUND r24, r25, r26, r27
  cpi   r20, 6
  brlo  5f
  cpi   r20, 8
  brsh  5f
  ; out_shift 6 or 7 (500 Hz, 1 kHz at the default ranges): << (8 - n) into a sign byte,
  ; then the low byte dropped, 25 cycles a bit fewer than SHR_FOUR's loop
  subi  r20, 8                  ; -2 or -1
  SHL_DROP_FOUR r20, r2, r3, r4, r5, r6, r7, r8, r9, r10, r11, r12, r13, r24, r25, r26, r27, r16, r17, r18, r19
  rjmp  4f
5:
  SHR_FOUR r20, r2, r3, r4, r5, r6, r7, r8, r9, r10, r11, r12, r13, r24, r25, r26, r27
4:
  ADD_Q r2, r3, r4, r5, 0
  ADD_Q r6, r7, r8, r9, 4
  ADD_Q r10, r11, r12, r13, 8
  ADD_Q r24, r25, r26, r27, 12
  brtc  renorm_body             ; (T: p was normalised, ni_body: |q| stays 1)
  Q15_ST 6                      ; s->q_q15 from the registers
  ldi   r16, 0x40
  Q15_ST_LO r11, r12, r13, 4
  Q15_ST_LO r7, r8, r9, 2
  Q15_ST_LO r3, r4, r5, 0
  clr   r24
  ret
  ; (else on into renorm_body, q in the accumulators)
.size integrate_body, .-integrate_body

; renorm_body (Y = q, also in r2-r5, r6-r9, r10-r13, r24-r27; ZERO = 0) -> r24:
; normalize_q's first pass (ahrs_fx.cpp) when |q|^2 - 1 is small enough for its series
; (then 0, with s->q_q15 made too: q is always s->q_q30, at s), else 1 with q as it was.
.type renorm_body, @function
renorm_body:
  ; |q|^2 - 1 = sum h^2 + (sum h l8) / 2^7 - 1 (Q28): n28 in r20-r23, hl in r29-r31 (Y
  ; saved), the components last to first (the sums are the same); the h kept for the
  ; correction: h0 r10:r11, h1 r12:r13, h2 r22:r23 (on the stack meanwhile), h3 r24:r25
  push  r28
  push  r29
  SPLIT r24, r25, r26, r27, 1
  movw  r24, r16                ; h3
  SPLIT r10, r11, r12, r13, 0
  push  r16                     ; h2
  push  r17
  SPLIT r6, r7, r8, r9, 0
  movw  r12, r16                ; h1
  SPLIT r2, r3, r4, r5, 0
  movw  r10, r16                ; h0
  ; e = n28 + floor(hl / 2^7) - 2^28, in r2-r5 (hl 2^8 / 2^15, its bytes moved up one)
  lsl   r29
  rol   r30
  rol   r31
  sbc   r14, r14                ; sign of hl
  movw  r2, r20
  movw  r4, r22
  add   r2, r30
  adc   r3, r31
  adc   r4, r14
  adc   r5, r14
  pop   r23
  pop   r22                     ; h2
  pop   r29
  pop   r28                     ; Y = q
  ldi   r26, 0x10
  sub   r5, r26
  ; |e| <= 2^20?
  tst   r5
  breq  .Lpos
  mov   r26, r5
  cpi   r26, 0xFF
  brne  .Lslow
  mov   r26, r4
  cpi   r26, 0xF0
  brlo  .Lslow
  rjmp  .Lsmall
.Lpos:
  mov   r26, r4
  cpi   r26, 0x10
  brlo  .Lsmall
  brne  .Lslow
  or    r3, r2                  ; e = 0x0010xxxx: only 0x00100000 itself passes
  brne  .Lslow                  ; (else r2 = r3 = 0 still)
  rjmp  .Lsmall
.Lslow:
  ldi   r24, 1
  rjmp  .Lret
.Lsmall:
  ; e31 = 8 e in r2-r5
  SHL32 r2, r3, r4, r5
  SHL32 r2, r3, r4, r5
  SHL32 r2, r3, r4, r5
  ; e16 = hi16(2 e31 + 0x8000) in r16:r17
  movw  r16, r4
  mov   r26, r3
  lsl   r26
  rol   r16
  rol   r17
  subi  r26, 0x80
  brcs  8f
  subi  r16, 0xFF
  sbci  r17, 0xFF
8:
  ; t = (((e16^2 + 0x80) >> 8) * 3) >> 3 in r18:r19 (0 .. 96). |e| <= 2^20 keeps
  ; |e16| <= 256: u = (e16^2 + 0x80) >> 8 from its low byte squared, or 256 for +-256
  mov   r26, r16
  sbrc  r17, 7
  neg   r26                     ; |e16| mod 256
  mul   r26, r26
  mov   r18, r1
  clr   r19
  lsl   r0
  adc   r18, ZERO               ; + bit 7, the rounding (255^2 + 0x80 < 2^16)
  tst   r26
  brne  7f
  tst   r17                     ; e16 = 0, or +-256 (r17 = 1 or 0xFF)
  breq  7f
  inc   r19                     ; u = 256
7:
  movw  r20, r18
  lsl   r18
  rol   r19
  add   r18, r20
  adc   r19, r21                ; 3u
  lsr   r19
  ror   r18
  lsr   r19
  ror   r18
  lsr   r19
  ror   r18
  ; c = sat16(t - w), w = (e31 + 0x80) >> 8 = (e31 >> 8) + bit 7 of e31, that bit the
  ; first borrow: a 24-bit difference r18:r19:r20
  clr   r20
  lsl   r2
  sbc   r18, r3
  sbc   r19, r4
  sbc   r20, r5
  ; fits int16 when r20 is the sign extension of r19
  mov   r26, r19
  lsl   r26
  sbc   r26, r26
  cp    r26, r20
  breq  9f
  ldi   r18, 0xFF
  ldi   r19, 0x7F
  tst   r20
  brpl  9f
  ldi   r18, 0x00
  ldi   r19, 0x80
9:
  movw  r6, r22                 ; h2, h3 out of correct_q's way
  movw  r8, r24
  movw  r30, r28
  adiw  r30, S_Q15              ; Z = s->q_q15 (q is s->q_q30, at s)
  movw  r16, r10
  rcall correct_q
  adiw  r28, 4
  movw  r16, r12
  rcall correct_q
  adiw  r28, 4
  movw  r16, r6
  rcall correct_q
  adiw  r28, 4
  movw  r16, r8
  rcall correct_q
  ldi   r24, 0
.Lret:
  ret
.size renorm_body, .-renorm_body

; uint8_t fx_avr_renorm(int32_t q[4]): renorm_body, for normalize_q
.global fx_avr_renorm
.type fx_avr_renorm, @function
fx_avr_renorm:
  rcall fx_save_all
  movw  r28, r24
  clr   ZERO
  ld    r2, Y                   ; q into the registers integrate_body leaves it in
  ldd   r3, Y+1
  ldd   r4, Y+2
  ldd   r5, Y+3
  ldd   r6, Y+4
  ldd   r7, Y+5
  ldd   r8, Y+6
  ldd   r9, Y+7
  ldd   r10, Y+8
  ldd   r11, Y+9
  ldd   r12, Y+10
  ldd   r13, Y+11
  ldd   r24, Y+12
  ldd   r25, Y+13
  ldd   r26, Y+14
  ldd   r27, Y+15
  rcall renorm_body
  clr   r1
  rjmp  fx_restore_all
.size fx_avr_renorm, .-fx_avr_renorm



; r24:r25 = q30_to_q15(r24-r27) (fx_math.cpp): round(v / 2^15), saturated. Clobbers
; r26, r27.
.type q15_of, @function
q15_of:
  Q15_HEAD q15_sat
  movw  r24, r26
  ret
; q15_of's saturation into r24:r25, after Q15_HEAD's branch to it (by S, the sign), for
; the callers that have its first steps in line
q15_sat:
  brlt  1f
  ldi   r24, 0xFF               ; >= 2^30: 32767
  ldi   r25, 0x7F
  ret
1:
  ldi   r24, 0x00               ; < -2^30: -32768
  ldi   r25, 0x80
  ret

; void fx_avr_q15_of4(const int32_t q[4], int16_t out[4]): refresh_q15 (ahrs_fx.cpp),
; out[i] = q30_to_q15(q[i]), for the cold paths that change q
.global fx_avr_q15_of4
.type fx_avr_q15_of4, @function
fx_avr_q15_of4:
  movw  r30, r24                ; Z = q
  movw  r26, r22                ; X = out
  ldi   r18, 4
1:
  ld    r24, Z+
  ld    r25, Z+
  ld    r20, Z+
  ld    r21, Z+
  push  r26
  push  r27
  movw  r26, r20
  rcall q15_of
  pop   r27
  pop   r26
  st    X+, r24
  st    X+, r25
  dec   r18
  brne  1b
  ret
.size fx_avr_q15_of4, .-fx_avr_q15_of4

; r24-r27 = A -+ B (A r2-r5, B r6-r9)
.macro SUM_AB
  movw  r24, r2
  movw  r26, r4
  add   r24, r6
  adc   r25, r7
  adc   r26, r8
  adc   r27, r9
.endm
.macro DIFF_AB
  movw  r24, r2
  movw  r26, r4
  sub   r24, r6
  sbc   r25, r7
  sbc   r26, r8
  sbc   r27, r9
.endm
; entry i of R = q15_of(r24-r27), of twice that with x2 (the caller's value fits), with
; q15_of in line but for its saturations. Clobbers r24-r27.
.macro STORE_R i, x2
.if \x2
  SHL32 r24, r25, r26, r27
.endif
  Q15_R26
  std   Z+K_R+2*\i, r26
  std   Z+K_R+2*\i+1, r27
.endm
; r24-r27 = 2^30 - 2 (r24-r27), then entry i
.macro DIAG i
  SHL32 r24, r25, r26, r27
  com   r24
  com   r25
  com   r26
  com   r27
  subi  r24, 0xFF
  sbci  r25, 0xFF
  sbci  r26, 0xFF
  sbci  r27, 0xFF - 0x40        ; + 1 + 2^30
  STORE_R \i, 0
.endm
.size q15_of, .-q15_of


; void fx_avr_rotation(Work* k, uint8_t rows): rotation_rows (ahrs_fx.cpp): the rows of
; R(q) that rows names (ROWS_ALL, ROWS_FIELD: 0 and 2, ROWS_GRAVITY: 2), from the Q15
; quaternion k->q. rotation_body takes the
; Q15 q's address in r20:r21 (fx_avr_fuse's is the state's copy, s->q_q15).
.global fx_avr_rotation
.type fx_avr_rotation, @function
fx_avr_rotation:
  rcall fx_save_all
  movw  r20, r24                ; q = k->q
.if K_Q != 0
.error "fx_avr_rotation takes k->q at k"
.endif
  rcall rotation_body
  clr   r1
  rjmp  fx_restore_all
.size fx_avr_rotation, .-fx_avr_rotation
.type rotation_body, @function
rotation_body:
  movw  r30, r24                ; Z = k
  mov   r14, r22                ; rows
  clr   ZERO
  movw  r26, r20                ; X = the Q15 q
  ld    r16, X+                 ; w
  ld    r17, X+
  ld    r18, X+                 ; x
  ld    r19, X+
  ld    r20, X+                 ; y
  ld    r21, X+
  ld    r22, X+                 ; z
  ld    r23, X
  sbrc  r14, 1                 ; (ROWS_GRAVITY: row 2 alone)
  rjmp  1f
  MULSS r2, r3, r4, r5, r18, r19, r20, r21          ; xy
  MULSS r6, r7, r8, r9, r16, r17, r22, r23          ; wz
  DIFF_AB
  STORE_R 1, 1                                         ; 2 (xy - wz)
  sbrc  r14, 0                 ; (ROWS_FIELD: no row 1)
  rjmp  1f
  SUM_AB
  STORE_R 3, 1                                         ; 2 (xy + wz)
1:
  MULSS r2, r3, r4, r5, r18, r19, r22, r23          ; xz
  MULSS r6, r7, r8, r9, r16, r17, r20, r21          ; wy
  DIFF_AB
  STORE_R 6, 1                                         ; 2 (xz - wy)
  sbrc  r14, 1                 ; (ROWS_GRAVITY: row 2 alone)
  rjmp  2f
  SUM_AB
  STORE_R 2, 1                                         ; 2 (xz + wy)
2:
  MULSS r2, r3, r4, r5, r20, r21, r22, r23          ; yz
  MULSS r6, r7, r8, r9, r16, r17, r18, r19          ; wx
  SUM_AB
  STORE_R 7, 1                                         ; 2 (yz + wx)
  tst   r14                    ; (row 1 only with ROWS_ALL)
  brne  3f
  DIFF_AB
  STORE_R 5, 1                                         ; 2 (yz - wx)
3:
  SQSS  r2, r3, r4, r5, r18, r19          ; xx
  SQSS  r6, r7, r8, r9, r20, r21          ; yy
  SUM_AB
  DIAG  8                                           ; 1 - 2 (xx + yy)
  sbrc  r14, 1                 ; (ROWS_GRAVITY: row 2 alone)
  rjmp  4f
  SQSS  r10, r11, r12, r13, r22, r23      ; zz
  movw  r24, r6
  movw  r26, r8
  add   r24, r10
  adc   r25, r11
  adc   r26, r12
  adc   r27, r13
  DIAG  0                                           ; 1 - 2 (yy + zz)
  sbrc  r14, 0
  ret
  movw  r24, r2
  movw  r26, r4
  add   r24, r10
  adc   r25, r11
  adc   r26, r12
  adc   r27, r13
  DIAG  4                                           ; 1 - 2 (xx + zz)
4:
  ret
.size rotation_body, .-rotation_body

; p = a b, unsigned 16 x 16 (p0 even)
.macro UMUL p0, p1, p2, p3, al, ah, bl, bh
  mul   \al, \bl
  movw  \p0, r0
  mul   \ah, \bh
  movw  \p2, r0
  mul   \ah, \bl
  add   \p1, r0
  adc   \p2, r1
  adc   \p3, ZERO
  mul   \al, \bh
  add   \p1, r0
  adc   \p2, r1
  adc   \p3, ZERO
.endm

; r24:r25 = rsqrt_core_q15(r24:r25) (fx_math.cpp): between the nodes a, b of
; fx_rsqrt_node, y = a - (((a - b) t + 0x8000) >> 16) with t the Q16 position: t = d << 8
; below x = 1/2 (d = x16 & 0xFF), d << 7 above (d = x16 & 0x1FF). Clobbers r18-r23, r26,
; r27, r30, r31, r0, r1; needs ZERO = 0.
.type rsqrt16, @function
rsqrt16:
  mov   r30, r25
  clr   r22                     ; bit 8 of d
  sbrc  r25, 7
  rjmp  1f
  andi  r30, 0x3F               ; i = (x16 >> 8) & 63
  rjmp  2f
1:
  lsr   r30
  andi  r30, 0x3F
  subi  r30, -64                ; i = 64 + ((x16 >> 9) & 63)
  sbrc  r25, 0
  inc   r22
2:
  clr   r31
  lsl   r30
  rol   r31
  subi  r30, lo8(-(fx_rsqrt_node))
  sbci  r31, hi8(-(fx_rsqrt_node))
  lpm   r18, Z+
  lpm   r19, Z+                 ; a
  lpm   r20, Z+
  lpm   r21, Z
  movw  r30, r18
  sub   r30, r20
  sbc   r31, r21                ; D = a - b, below 2^10
  mul   r30, r24
  movw  r26, r0
  mul   r31, r24
  add   r27, r0
  clr   r23
  adc   r23, r1                 ; P = D (d & 0xFF) in r26:r27:r23
  sbrc  r25, 7
  rjmp  3f
  lsl   r26                     ; below: (P + 128) >> 8 = P >> 8 + bit 7 of P
  adc   r27, ZERO
  adc   r23, ZERO
  rjmp  4f
3:
  sbrs  r22, 0
  rjmp  5f
  add   r27, r30                ; + D 2^8 for bit 8 of d
  adc   r23, r31
5:
  subi  r27, 0xFF               ; above: (P + 256) >> 9 = ((P >> 8) + 1) >> 1
  sbci  r23, 0xFF
  lsr   r23
  ror   r27
4:
  sub   r18, r27
  sbc   r19, r23
  movw  r24, r18
  ret
.size rsqrt16, .-rsqrt16

; r4:r5 = the saturation of unit_from_normalized's output word for k = 1, sat16((p +
; 0x4000) >> 15), after UNIT_OUT's steps found it beyond int16 (V): by C, bit 31 of
; p + 0x4000. Clobbers r18.
.type unit_round_sat, @function
unit_round_sat:
  brcs  2f
  ldi   r18, 0xFF               ; >= 2^15: 32767
  mov   r4, r18
  ldi   r18, 0x7F
  mov   r5, r18
  ret
2:
  clr   r4                      ; < -2^15: -32768
  ldi   r18, 0x80
  mov   r5, r18
  ret
.size unit_round_sat, .-unit_round_sat

; Y+ = the output word for g (gl:gl+1) times y (r20:r21)
.macro UNIT_OUT gl, gh
  movw  r16, \gl
  mulsu r17, r21
  movw  r4, r0
  mul   r16, r20
  movw  r2, r0
  mulsu r17, r20
  sbc   r5, ZERO
  add   r3, r0
  adc   r4, r1
  adc   r5, ZERO
  mul   r16, r21
  add   r3, r0
  adc   r4, r1
  adc   r5, ZERO                ; p = g y
  brtc  73f
  ldi   r18, 0x40               ; k = 1: sat16((p + 0x4000) >> 15)
  add   r3, r18
  adc   r4, ZERO
  adc   r5, ZERO
  lsl   r3
  rol   r4
  rol   r5                      ; bit 31 of p + 0x4000 in C; V = N xor C: beyond int16
  brvc  74f
  rcall unit_round_sat
  rjmp  74f
73:
  lsl   r3                      ; k = 0: hi16(p + 0x8000) = hi16(p) + bit 15 of p
  adc   r4, ZERO
  adc   r5, ZERO
74:
  st    Y+, r4
  st    Y+, r5
.endm

; unit_from_normalized (ahrs_fx.cpp) from registers: g0 r6:r7, g1 r8:r9, g2 r10:r11 (n >= 3),
; g3 r12:r13 (n = 4), n = r14 (2..4), the largest magnitude in [2^14, 2^15); the n words
; of the unit vector to Y+ (advanced). Clobbers r0-r5, r16-r27, r30, r31, T; ZERO = 0.
.type unit_tail, @function
unit_tail:
  movw  r16, r6
  SQSS  r2, r3, r4, r5, r16, r17
  movw  r16, r8
  SQACC r2, r3, r4, r5, r16, r17
  mov   r24, r14
  cpi   r24, 3
  brlo  unit_tail_sum
  movw  r16, r10
  SQACC r2, r3, r4, r5, r16, r17
  cpi   r24, 4
  brlo  unit_tail_sum
  movw  r16, r12
  SQACC r2, r3, r4, r5, r16, r17
; (entered here with sum g^2 already in r2-r5)
unit_tail_sum:
  clt                           ; sum g^2 in [2^28, 2^32)
  mov   r24, r5
  cpi   r24, 0x40
  brsh  2f
  set                           ; below 2^30: k = 1, sum << 2
  SHL32 r2, r3, r4, r5
  SHL32 r2, r3, r4, r5
2:
  movw  r24, r4                 ; round_hi16(sum)
  sbrs  r3, 7
  rjmp  3f
  adiw  r24, 1
  brne  3f
  sbiw  r24, 1                  ; 0xFFFF stays
3:
  rcall rsqrt16
  movw  r20, r24                ; y
  UNIT_OUT r6, r7
  UNIT_OUT r8, r9
  mov   r24, r14
  cpi   r24, 3
  brlo  4f
  UNIT_OUT r10, r11
  cpi   r24, 4
  brlo  4f
  UNIT_OUT r12, r13
4:
  ret
.size unit_tail, .-unit_tail

; void fx_avr_unit_n(const int16_t* g, uint8_t n, int16_t* out): unit_from_normalized
; (n = 2..4; out may be g)
.global fx_avr_unit_n
.type fx_avr_unit_n, @function
fx_avr_unit_n:
  rcall fx_save_all
  movw  r30, r24
  mov   r14, r22
  movw  r28, r20
  clr   ZERO
  ld    r6, Z+
  ld    r7, Z+
  ld    r8, Z+
  ld    r9, Z+
  cpi   r22, 3
  brlo  1f
  ld    r10, Z+
  ld    r11, Z+
  cpi   r22, 4
  brlo  1f
  ld    r12, Z+
  ld    r13, Z+
1:
  rcall unit_tail
  clr   r1
  rjmp  fx_restore_all
.size fx_avr_unit_n, .-fx_avr_unit_n

; uint8_t fx_avr_unit3(const int16_t in[3], uint8_t negate, int16_t out[3]): unit3
; (ahrs_fx.cpp): -32768 read as -32767, negated when asked, shifted left until the largest
; magnitude is in [2^14, 2^15) (normalize_n of values below 2^15), then unit_tail.
; Returns 0 for a zero vector (out then holds zeros; the callers never pass one).
.global fx_avr_unit3
.type fx_avr_unit3, @function
fx_avr_unit3:
  rcall fx_save_all
  clt
  rcall unit3_body
  clr   r1
  rjmp  fx_restore_all
.size fx_avr_unit3, .-fx_avr_unit3

; dst = the next int16 at Z (advanced), -32768 read as -32767, negated with NEG; its
; magnitude ORed into r24:r25. Clobbers r16-r18.
.macro LOAD_C dl, neg
  ld    r16, Z+
  ld    r17, Z+
  cpi   r17, 0x80
  cpc   r16, ZERO               ; (Z only when r17 = 0x80, no borrow, and r16 = 0)
  brne  1f
  ldi   r16, 0x01               ; -32768 -> -32767
1:
.if \neg
  com   r17                     ; negate
  neg   r16
  sbci  r17, 0xFF
.endif
  movw  \dl, r16
  sbrs  r17, 7
  rjmp  3f
  com   r17                     ; |c| (c != -32768 here)
  neg   r16
  sbci  r17, 0xFF
3:
  or    r24, r16
  or    r25, r17
.endm

; unit3_body (in r24:r25, negate r22, out r20:r21) -> r24: unit3, Y = out (advanced).
; With T set, r2-r5 holds the sum of the squares of `in` (fx_avr_fuse has it for the
; rejection window; none is -32768), which is then shifted along instead of computed again.
.type unit3_body, @function
unit3_body:
  clr   ZERO
  movw  r30, r24                ; Z = in
  movw  r28, r20                ; Y = out
  clr   r20                     ; the shift
  clr   r24                     ; mx
  clr   r25
  tst   r22
  breq  65f
  LOAD_C r6, 1
  LOAD_C r8, 1
  LOAD_C r10, 1
  rjmp  66f
65:
  LOAD_C r6, 0
  LOAD_C r8, 0
  LOAD_C r10, 0
66:
  sbiw  r24, 0
  brne  5f
  st    Y+, ZERO                ; zero vector
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  clr   r24
  ret
5:
  cpi   r25, 0x04
  brsh  6f                      ; mx >= 2^10 (an accelerometer's 1 g): a bit at a time
  cpi   r24, 0x40               ; whole bytes first: mx < 2^6 -> << 8
  cpc   r25, ZERO
  brsh  60f
  mov   r7, r6
  clr   r6
  mov   r9, r8
  clr   r8
  mov   r11, r10
  clr   r10
  mov   r25, r24
  clr   r24
  ldi   r20, 8
  rjmp  6f
60:
  ldi   r23, 0                  ; mx in [2^6, 2^10) (a field's counts): the shift n of
                                ; 5..8 as a byte left, then k = 8 - n right, on 24 bits;
                                ; k = the bit length of mx - 7
  tst   r25
  brne  61f
  sbrc  r24, 7
  inc   r23                     ; [2^7, 2^8): 1
  rjmp  62f
61:
  ldi   r23, 2                  ; [2^8, 2^9): 2
  sbrc  r25, 1
  inc   r23                     ; [2^9, 2^10): 3
62:
  ldi   r20, 8
  sub   r20, r23                ; n
  clr   r26                     ; each word as hi:lo:0
  clr   r27
  clr   r21
  rjmp  64f
63:
  asr   r7
  ror   r6
  ror   r26
  asr   r9
  ror   r8
  ror   r27
  asr   r11
  ror   r10
  ror   r21
64:
  subi  r23, 1
  brcc  63b
  mov   r7, r6                  ; the low 16 bits (the top byte is their sign)
  mov   r6, r26
  mov   r9, r8
  mov   r8, r27
  mov   r11, r10
  mov   r10, r21
  rjmp  7f
6:
  sbrc  r25, 6
  rjmp  7f                      ; mx >= 2^14
  SHL_WORDS r6, r7, r8, r9, r10, r11, r24, r25
  inc   r20
  rjmp  6b
7:
  ldi   r24, 3
  mov   r14, r24
  brts  8f
  rcall unit_tail
  ldi   r24, 1
  ret
8:
  tst   r20                     ; the sum of squares << 2 shift
  breq  9f
  SHL32 r2, r3, r4, r5
  SHL32 r2, r3, r4, r5
  dec   r20
  rjmp  8b
9:
  rcall unit_tail_sum
  ldi   r24, 1
  ret
.size unit3_body, .-unit3_body


; the int32 at Z+off = acc / 2 (floor), or += it
.macro HALF_ST a0, a1, a2, a3, off
  asr   \a3
  ror   \a2
  ror   \a1
  ror   \a0
  std   Z+\off, \a0
  std   Z+\off+1, \a1
  std   Z+\off+2, \a2
  std   Z+\off+3, \a3
.endm
.macro HALF_ADD a0, a1, a2, a3, off
  asr   \a3
  ror   \a2
  ror   \a1
  ror   \a0
  ldd   r0, Z+\off
  add   \a0, r0
  std   Z+\off, \a0
  ldd   r0, Z+\off+1
  adc   \a1, r0
  std   Z+\off+1, \a1
  ldd   r0, Z+\off+2
  adc   \a2, r0
  std   Z+\off+2, \a2
  ldd   r0, Z+\off+3
  adc   \a3, r0
  std   Z+\off+3, \a3
.endm

; c x m (cross_into, before halving): c in r16:r17, r18:r19, r20:r21, X = m (advanced by
; 6). r2-r5 = c1 m2 - c2 m1, r6-r9 = c2 m0 - c0 m2, r10-r13 = c0 m1 - c1 m0.
.type cross_sub, @function
cross_sub:
  clr   r2
  clr   r3
  movw  r4, r2
  movw  r10, r2
  movw  r12, r2
  ld    r22, X+
  ld    r23, X+
  MULSS r6, r7, r8, r9, r20, r21, r22, r23          ; c2 m0
  MSCC  r10, r11, r12, r13, r18, r19, r22, r23      ; - c1 m0
  ld    r22, X+
  ld    r23, X+
  MSCC  r2, r3, r4, r5, r20, r21, r22, r23          ; - c2 m1
  MACC  r10, r11, r12, r13, r16, r17, r22, r23      ; + c0 m1
  ld    r22, X+
  ld    r23, X+
  MACC  r2, r3, r4, r5, r18, r19, r22, r23          ; + c1 m2
  MSCC  r6, r7, r8, r9, r16, r17, r22, r23          ; - c0 m2
  ret
.size cross_sub, .-cross_sub


; r2-r5 = row . m, Z = row (advanced by 6), m in r16-r21
.type row3_sub, @function
row3_sub:
  DOT3_AT Z, r2, r3, r4, r5
  movw  r24, r2
  movw  r26, r4
  rjmp  q15_of

; r24:r25 = sqrt_q30_to_q15(r2-r5) (fx_math.cpp): normalize_even, x = round_hi16,
; sqrt = x rsqrt(x) (Q31) >> (15 + k), rounded, at most 0xFFFF. Clobbers r2-r14,
; r16-r27, r30, r31.
.type sqrt_sub, @function
sqrt_sub:
  mov   r24, r2
  or    r24, r3
  or    r24, r4
  or    r24, r5
  brne  1f
  clr   r25
  ret
1:
  clr   r14                     ; k
2:
  tst   r5                      ; n < 2^22: a byte (k += 4)
  brne  3f
  mov   r24, r4
  cpi   r24, 0x40
  brsh  3f
  mov   r5, r4
  mov   r4, r3
  mov   r3, r2
  clr   r2
  ldi   r24, 4
  add   r14, r24
  rjmp  2b
3:
  mov   r24, r5                 ; n < 2^30: two bits (k += 1)
  cpi   r24, 0x40
  brsh  4f
  SHL32 r2, r3, r4, r5
  SHL32 r2, r3, r4, r5
  inc   r14
  rjmp  3b
4:
  movw  r24, r4                 ; round_hi16(n)
  sbrs  r3, 7
  rjmp  5f
  adiw  r24, 1
  brne  5f
  sbiw  r24, 1
5:
  movw  r16, r24
  rcall rsqrt16
  UMUL  r2, r3, r4, r5, r16, r17, r24, r25          ; x rsqrt(x), Q31
  ldi   r24, 14
  add   r24, r14                ; >> (14 + k), then + 1 >> 1
6:
  cpi   r24, 8
  brlo  7f
  mov   r2, r3
  mov   r3, r4
  mov   r4, r5
  clr   r5
  subi  r24, 8
  rjmp  6b
7:
  cpi   r24, 4
  brlo  71f
  clr   r6                      ; 4..7 bits: << (8 - n) into a fifth byte, the low one
  subi  r24, 8                  ; dropped (k = 1, the usual field, takes 7: one step)
70:
  lsl   r2
  rol   r3
  rol   r4
  rol   r5
  rol   r6
  inc   r24
  brne  70b
  mov   r2, r3
  mov   r3, r4
  mov   r4, r5
  mov   r5, r6
  rjmp  8f
71:
  tst   r24
  breq  8f
  lsr   r5
  ror   r4
  ror   r3
  ror   r2
  dec   r24
  rjmp  71b
8:
  ldi   r24, 1
  add   r2, r24
  adc   r3, ZERO
  adc   r4, ZERO
  adc   r5, ZERO
  lsr   r5
  ror   r4
  ror   r3
  ror   r2
  movw  r24, r2
  or    r4, r5
  breq  9f
  ldi   r24, 0xFF
  ldi   r25, 0xFF
9:
  ret
.size sqrt_sub, .-sqrt_sub

.macro ZK off                   ; Z = k + off
  movw  r30, r28
  subi  r30, lo8(-(\off))
  sbci  r31, hi8(-(\off))
.endm
.macro XK off                   ; X = k + off
  movw  r26, r28
  subi  r26, lo8(-(\off))
  sbci  r27, hi8(-(\off))
.endm
.size row3_sub, .-row3_sub

; k->e[i] = q30_to_q15(bx r[i] + hz r[6 + i]) (Y = k), bx r16:r17, hz r18:r19. Clobbers
; r20-r27.
.macro E_ROW i
  ldd   r20, Y+K_R+2*\i
  ldd   r21, Y+K_R+2*\i+1
  ldd   r22, Y+K_R+12+2*\i
  ldd   r23, Y+K_R+12+2*\i+1
  MULSS r24, r25, r26, r27, r16, r17, r20, r21
  MACC  r24, r25, r26, r27, r18, r19, r22, r23
  Q15_R26                       ; q15_of in line
  std   Y+K_E+2*\i, r26
  std   Y+K_E+2*\i+1, r27
.endm

; v (k->v) = c x m / 2, or += it (op HALF_ST or HALF_ADD), or in r2-r13 alone (HALF_REG,
; HALF_ADD_REG): c and m the Q15 vectors at Y+c_off and Y+m_off (Y = k)
.macro CROSS_V c_off, m_off, op
  ldd   r16, Y+\c_off
  ldd   r17, Y+\c_off+1
  ldd   r18, Y+\c_off+2
  ldd   r19, Y+\c_off+3
  ldd   r20, Y+\c_off+4
  ldd   r21, Y+\c_off+5
  XK    \m_off
  rcall cross_sub
  ZK    K_V
  \op  r2, r3, r4, r5, 0
  \op  r6, r7, r8, r9, 4
  \op  r10, r11, r12, r13, 8
.endm
; acc / 2 (floor), in registers only; or that plus the int32 at Z+off
.macro HALF_REG a0, a1, a2, a3, off
  ASR32 \a0, \a1, \a2, \a3
.endm
.macro HALF_ADD_REG a0, a1, a2, a3, off
  ASR32 \a0, \a1, \a2, \a3
  ldd   r0, Z+\off
  add   \a0, r0
  ldd   r0, Z+\off+1
  adc   \a1, r0
  ldd   r0, Z+\off+2
  adc   \a2, r0
  ldd   r0, Z+\off+3
  adc   \a3, r0
.endm

; gradient_body (k r24:r25, mag r22): the gradient terms of ahrs_fx_update, then on into
; direction_regs (u):
;   s = (a_z - e_g,z) 2^12, v = e_g x a / 2                  (ahrs_fx_update, cross_into)
; and with mag, field_terms: h_z = r2 . m, b_x = sqrt(|m|^2 - h_z^2), e = b_x r0 + h_z r2,
;   s += (b_x sat16(m_x - e_x) + h_z sat16(m_z - e_z)) >> 3, v += e x m / 2.
; The terms come in another order than the C++'s, the same integers: each is halved on
; its own before the sums. v's last sum is left in r2-r13 for direction_regs, not stored
; (k->v keeps e_g x a / 2).
; r16:r17 = sat16(k->m[i] - k->e[i]) (Y = k): V says the 16-bit difference overflowed
.macro M_MINUS_E i
  ldd   r16, Y+K_M+2*\i
  ldd   r17, Y+K_M+2*\i+1
  ldd   r0, Y+K_E+2*\i
  sub   r16, r0
  ldd   r0, Y+K_E+2*\i+1
  sbc   r17, r0
  brvc  77f
  rcall sat16_sub
77:
.endm
; a0-a3 = (a_z - e_g,z) << 14 (Q29), from k (Y): 17 bits, the sign byte in r24, then two
; bytes to the left and 2 bits to the right. Clobbers r0, r24.
.macro S_GRAVITY a0, a1, a2, a3
  ldd   \a1, Y+K_A+4
  ldd   \a2, Y+K_A+5
  ldd   r0, Y+K_R+16
  sub   \a1, r0
  ldd   r0, Y+K_R+17
  sbc   \a2, r0
  ldi   r24, 0                  ; (LDI keeps S)
  brge  72f
  ldi   r24, 0xFF
72:
  mov   \a3, \a2
  mov   \a2, \a1
  clr   \a1
  clr   \a0
  asr   r24
  ror   \a3
  ror   \a2
  ror   \a1
  asr   r24
  ror   \a3
  ror   \a2
  ror   \a1
.endm
; k->s = r2-r5 (Y = k; K_S is beyond LDD's reach)
.macro ST_S
  ZK    K_S
  std   Z+0, r2
  std   Z+1, r3
  std   Z+2, r4
  std   Z+3, r5
.endm

.type gradient_body, @function
gradient_body:
  clr   ZERO
  movw  r28, r24                ; Y = k
  mov   r14, r22
  tst   r14
  brne  1f
  CROSS_V K_R+12, K_A, HALF_REG  ; 6-DOF: v = e_g x a / 2 (e_g = row 2), in r2-r13
  S_GRAVITY r16, r17, r18, r19  ; s = a_z - e_g,z, in the registers direction_regs takes
  adiw  r28, K_V
  rjmp  direction_regs_s
1:
  ldd   r16, Y+K_M+0
  ldd   r17, Y+K_M+1
  ldd   r18, Y+K_M+2
  ldd   r19, Y+K_M+3
  ldd   r20, Y+K_M+4
  ldd   r21, Y+K_M+5
  ZK    K_R+12
  rcall row3_sub
  movw  r10, r24                ; hz
  SQSS  r2, r3, r4, r5, r16, r17
  SQACC r2, r3, r4, r5, r18, r19
  SQACC r2, r3, r4, r5, r20, r21
  movw  r16, r10
  SQSS  r6, r7, r8, r9, r16, r17
  sub   r2, r6                  ; |m|^2 - hz^2, at least 0
  sbc   r3, r7
  sbc   r4, r8
  sbc   r5, r9
  brpl  3f
  clr   r2
  clr   r3
  movw  r4, r2
3:
  push  r10
  push  r11
  rcall sqrt_sub                ; bx = sqrt(|m|^2 - hz^2)
  pop   r11
  pop   r10
  sbrs  r25, 7
  rjmp  2f
  ldi   r24, 0xFF               ; > 32767: 32767
  ldi   r25, 0x7F
2:
  movw  r12, r24                ; bx (kept in r12:r13, hz in r10:r11)
  ; e_i = q30_to_q15(bx r0i + hz r2i)
  movw  r16, r12
  movw  r18, r10
  E_ROW 0
  E_ROW 1
  E_ROW 2
  ; s += (bx sat16(m_x - e_x) + hz sat16(m_z - e_z)) >> 3
  M_MINUS_E 0
  movw  r18, r12
  MULSS r2, r3, r4, r5, r16, r17, r18, r19
  M_MINUS_E 2
  movw  r18, r10
  MACC  r2, r3, r4, r5, r16, r17, r18, r19
  ASR32 r2, r3, r4, r5
  S_GRAVITY r6, r7, r8, r9      ; s = (a_z - e_g,z) + that
  add   r2, r6
  adc   r3, r7
  adc   r4, r8
  adc   r5, r9
  ST_S
  CROSS_V K_R+12, K_A, HALF_ST   ; v = e_g x a / 2
  CROSS_V K_E, K_M, HALF_ADD_REG ; v += e x m / 2
  rjmp  direction_regs
.size gradient_body, .-gradient_body

; p = a b, a signed (al, ah in r16-r23), b unsigned (bl in r16-r23), 32 bit, p0 even
.macro MULSU16 p0, p1, p2, p3, al, ah, bl, bh
  mulsu \ah, \bh
  movw  \p2, r0
  mul   \al, \bl
  movw  \p0, r0
  mulsu \ah, \bl
  sbc   \p3, ZERO
  add   \p1, r0
  adc   \p2, r1
  adc   \p3, ZERO
  mul   \al, \bh
  add   \p1, r0
  adc   \p2, r1
  adc   \p3, ZERO
.endm

; r22-r25 = mulhi_round_s16_u32(r16:r17, r10-r13) (fx_math.cpp):
;   a bh + ((a bl + 0x8000) >> 16), the second product only when bh is not 0. For the
;   gains' usual forms its callers have one product of their own (inc_t_sub, bias_sub).
;   Clobbers r2-r5, r18-r21.
.type mulhi_round_sub, @function
mulhi_round_sub:
  movw  r18, r10
  MULSU16 r2, r3, r4, r5, r16, r17, r18, r19        ; a bl
  ldi   r18, 0x80
  add   r3, r18
  adc   r4, ZERO
  adc   r5, ZERO                                    ; (a bl + 0x8000) >> 16 = r5:r4
  clr   r18
  sbrc  r5, 7
  com   r18
  movw  r22, r4
  mov   r24, r18
  mov   r25, r18
  cp    r12, ZERO
  cpc   r13, ZERO
  brne  1f
  ret
1:
  movw  r20, r12
  MULSU16 r2, r3, r4, r5, r16, r17, r20, r21        ; a bh
  add   r22, r2
  adc   r23, r3
  adc   r24, r4
  adc   r25, r5
  ret

.size mulhi_round_sub, .-mulhi_round_sub

; One bias component (47), (48): the int32 at X (advanced by 4) += mulhi_round(u, zdt),
; clamped to +-2^30; u in r16:r17, zdt in r10-r13. The term comes in r22-r25 with the
; carry in: with zdt below 2^16 (its usual size), round(P / 2^16) of P = u zdt is
; (P >> 16) + bit 15 of P, that bit the carry; else mulhi_round_sub's, carry 0.
; Clobbers r2-r5, r18-r25.
.type bias_sub, @function
bias_sub:
  cp    r12, ZERO
  cpc   r13, ZERO
  brne  1f
  movw  r18, r10
  MULSU16 r20, r21, r22, r23, r16, r17, r18, r19    ; P = u zdt
  clr   r24
  sbrc  r23, 7
  com   r24
  mov   r25, r24                                    ; (P >> 16 sign-extended)
  lsl   r21
  rjmp  2f
1:
  rcall mulhi_round_sub                             ; r22-r25 = u zdt
  clc
2:
  ld    r19, X
  adc   r19, r22
  st    X+, r19
  ld    r19, X
  adc   r19, r23
  st    X+, r19
  ld    r19, X
  adc   r19, r24
  st    X+, r19
  ld    r19, X
  adc   r19, r25
  st    X+, r19
  cpi   r19, 0x40               ; within +-2^30 (always but in absurd states)
  brlo  3f
  cpi   r19, 0xC0
  brsh  3f
  ldi   r20, 0x40               ; at or above 2^30: 2^30
  sbrc  r19, 7
  ldi   r20, 0xC0               ; below -2^30: -2^30
  st    -X, r20
  st    -X, ZERO
  st    -X, ZERO
  st    -X, ZERO
  adiw  r26, 4
3:
  ret
.size bias_sub, .-bias_sub

; r2-r5 = r2:r3 (zero-extended) - mulhi_round_s16_u32(r16:r17, r10-r13): (43)'s
; t + 2^15 = resid_ob - round(u bdt / 2^16). With bdt = b2 2^16 (its usual form,
; dt_changed; increment_body sets T for it), that is u b2 exactly: u_lo b2, then u_hi b2
; 2^8, subtracted as they come (INC_T_B2, in line); else inc_t_sub. Clobbers r18-r25.
.macro INC_T_B2
  clr   r4
  clr   r5
  mul   r16, r12                ; u_lo b2
  sub   r2, r0
  sbc   r3, r1
  sbc   r4, ZERO
  sbc   r5, ZERO
  mov   r18, r12
  mulsu r17, r18                ; u_hi b2, signed: C its sign
  sbc   r24, r24
  sub   r3, r0
  sbc   r4, r1
  sbc   r5, r24
.endm
.type inc_t_sub, @function
inc_t_sub:
  push  r2
  push  r3
  push  r10
  push  r11
  push  r12
  push  r13
  push  r30
  push  r31
  movw  r30, r10                ; Z = the dt constants: bdt into r10-r13
  ldd   r10, Z+D_BDT
  ldd   r11, Z+D_BDT+1
  ldd   r12, Z+D_BDT+2
  ldd   r13, Z+D_BDT+3
  rcall mulhi_round_sub                             ; r22-r25 = u bdt
  pop   r31
  pop   r30
  pop   r13
  pop   r12
  pop   r11
  pop   r10
  pop   r3
  pop   r2
  sub   r2, r22
  sbc   r3, r23
  mov   r4, ZERO
  sbc   r4, r24
  mov   r5, ZERO
  sbc   r5, r25
  ret
.size inc_t_sub, .-inc_t_sub

; One component of the body increment p (increment, ahrs_fx.cpp). Y = s, Z = k, X = gyro
; (advanced when GYRO), the dt constants r10:r11 (inc_t_sub reads bdt there), bdt's b2
; r12 and its form in T, kdt r8:r9, p_max r6:r7, r14 |= 1 when clamped. The
; residues are in offset binary (+ 2^15), so t + 2^15 is formed, not t.
.macro INC_STEP i, gyro
  ldd   r16, Z+K_U+2*\i
  ldd   r17, Z+K_U+2*\i+1
  ldd   r2, Y+S_PRESID+2*\i
  ldd   r3, Y+S_PRESID+2*\i+1
  brts  70f                                         ; t + 2^15 = resid_ob - u bdt   (43)
  rcall inc_t_sub
  rjmp  71f
70:
  INC_T_B2
71:
.if \gyro
  ; (49): rate = gyro - bias, to whole counts with the residue carried: the borrow of
  ; resid_ob - (uint16) bias is -carry, and its 16 bits the new resid_ob
  ldd   r16, Y+S_GRESID+2*(\i-1)
  ldd   r17, Y+S_GRESID+2*(\i-1)+1
  ldd   r0, Y+S_BIAS+4*(\i-1)
  sub   r16, r0
  ldd   r0, Y+S_BIAS+4*(\i-1)+1
  sbc   r17, r0
  std   Y+S_GRESID+2*(\i-1), r16
  std   Y+S_GRESID+2*(\i-1)+1, r17
  ld    r16, X+
  ld    r17, X+                                     ; gyro
  ldd   r0, Y+S_BIAS+4*(\i-1)+2
  sbc   r16, r0                                     ; + carry, - hi16(bias)
  ldd   r0, Y+S_BIAS+4*(\i-1)+3
  sbc   r17, r0
  brvc  72f                                         ; rate = sat16 of that: V when the
  rcall sat16_sub                                   ; exact difference is beyond int16
72:
  movw  r18, r8
  MULSU16 r20, r21, r22, r23, r16, r17, r18, r19    ; rate kdt   (12)
  add   r2, r20
  adc   r3, r21
  adc   r4, r22
  adc   r5, r23
.endif
  PSTEP
  std   Z+K_P+2*\i, r24
  std   Z+K_P+2*\i+1, r25
  std   Y+S_PRESID+2*\i, r2
  std   Y+S_PRESID+2*\i+1, r3
.endm

; r16:r17 = the int16 saturation of a 16-bit difference that overflowed (V), by its sign
; (S, which the LDIs keep)
.type sat16_sub, @function
sat16_sub:
  ldi   r16, 0xFF
  ldi   r17, 0x7F
  brge  1f
  ldi   r16, 0x00
  ldi   r17, 0x80
1:
  ret
.size sat16_sub, .-sat16_sub

; From t + 2^15 (r2-r5): p = its high word (round(t / 2^16)) clamped to +-p_max (r14 |= 1
; then) into r24:r25; the new residue's offset binary into r2:r3. Unclamped, that is the
; low word as it is (PSTEP's tests, in line); clamped (pstep_hi, pstep_lo), t + 2^15 -
; p 2^16 when its high word is 0 (the residue fits int16), else 0x8000 (a residue of 0).
.macro PSTEP
  movw  r24, r4
  sbrc  r25, 7
  rjmp  75f
  cp    r24, r6
  cpc   r25, r7
  brlt  77f
  rcall pstep_hi                ; p >= p_max
  rjmp  77f
75:
  movw  r20, r24
  add   r20, r6
  adc   r21, r7                 ; p + p_max: -p_max < p < 0 keeps it in int16
  brmi  76f
  or    r20, r21
  brne  77f
76:
  rcall pstep_lo                ; p <= -p_max
77:
.endm
.type pstep_hi, @function
pstep_hi:
  movw  r24, r6                 ; p_max
  rjmp  1f
pstep_lo:
  clr   r24
  clr   r25
  sub   r24, r6
  sbc   r25, r7                 ; -p_max
1:
  ldi   r20, 1
  or    r14, r20
  sub   r4, r24
  sbc   r5, r25                 ; the high word of t + 2^15 - p 2^16
  or    r4, r5
  breq  2f
  clr   r2                      ; the residue does not fit: 0
  ldi   r20, 0x80
  mov   r3, r20
2:
  ret
.size pstep_hi, .-pstep_hi

; increment_body (s r24:r25, k r22:r23, gyro r20:r21, the mode's FUSE_ZETA and
; FUSE_ACCEL bits r18, the dt constants r16:r17; called from fx_avr_fuse) -> r24:
; the bias update (47), (48) when zeta is on and there is a gradient, then increment()'s
; p_1..p_3, then on through ni_body (p_0 or p') and integrate_body, whose result it
; returns; p's clamped flag goes into fx_avr_fuse's frame (ARG_CLAMPED).
.if D_KDT_FRAC != D_P_MAX + 2 || D_KDT_ACC != D_KDT_FRAC + 1 || D_BDT != D_KDT + 2
.error "increment_body reads p_max, kdt_frac, kdt_acc in a row, and kdt then bdt"
.endif
.if S_BIAS_COUNT != S_BIAS_SUM + 6 || BIAS_BATCH != 8
.error "increment_body reads bias_count after the three sums, and divides u_v by 8"
.endif
; bias_sum_q12[i] (Z+off) += round(u_v[i] / 8) (X, advanced by 2), saturated (bias_step)
.macro BIAS_SUM off
  ld    r16, X+
  ld    r17, X+
  asr   r17
  ror   r16
  asr   r17
  ror   r16
  asr   r17
  ror   r16                     ; u >> 3, and bit 2 of u in C: round(u / 8)
  ldd   r18, Z+\off
  ldd   r19, Z+\off+1
  adc   r16, r18
  adc   r17, r19
  brvc  7f
  rcall sat16_sub
7:
  std   Z+\off, r16
  std   Z+\off+1, r17
.endm

; bias_step's every 8th sample (Z = s->bias_sum_q12, Y = s, the dt constants r10:r11,
; kept): the bias += mulhi_round(sum, zdt), clamped, and the sums zeroed. Clobbers
; r12, r13, r16-r27.
.type bias_flush, @function
bias_flush:
  push  r10
  push  r11
  movw  r26, r10
  adiw  r26, D_ZDT
  ld    r10, X+
  ld    r11, X+
  ld    r12, X+
  ld    r13, X
  push  r24
  push  r25
  movw  r26, r28
  adiw  r26, S_BIAS             ; X = s->gyro_bias_q16
  ld    r16, Z
  ldd   r17, Z+1
  rcall bias_sub                ; gyro_bias[i] += mulhi_round(sum[i], zdt)
  ldd   r16, Z+2
  ldd   r17, Z+3
  rcall bias_sub
  ldd   r16, Z+4
  ldd   r17, Z+5
  rcall bias_sub
  st    Z, ZERO
  std   Z+1, ZERO
  std   Z+2, ZERO
  std   Z+3, ZERO
  std   Z+4, ZERO
  std   Z+5, ZERO
  pop   r25
  pop   r24
  pop   r11
  pop   r10
  ret
.size bias_flush, .-bias_flush

.type increment_body, @function
increment_body:
  clr   ZERO
  movw  r28, r24                ; Y = s
  movw  r30, r22                ; Z = k
  movw  r6, r20                 ; gyro (X later)
  movw  r10, r16                ; the dt constants
  cpi   r18, FUSE_ZETA | FUSE_ACCEL
  breq  3f                      ; zeta on, and a gradient (bias_step)
  rjmp  1f
3:
  movw  r24, r30                ; k
  movw  r26, r30
  adiw  r26, K_U+2              ; X = u_v
  movw  r30, r28
  subi  r30, lo8(-(S_BIAS_SUM))
  sbci  r31, hi8(-(S_BIAS_SUM)) ; Z = s->bias_sum_q12
  BIAS_SUM 0
  BIAS_SUM 2
  BIAS_SUM 4
  ldd   r16, Z+6                ; bias_count
  inc   r16
  cpi   r16, BIAS_BATCH
  brlo  2f
  rcall bias_flush
  clr   r16
2:
  std   Z+6, r16
  movw  r30, r24                ; Z = k
1:
  movw  r26, r10
  adiw  r26, D_P_MAX
  ld    r16, X+
  ld    r17, X+
  ld    r18, X+                 ; kdt_frac
  ld    r19, X                  ; kdt_acc += kdt_frac: its carry is this sample's + 1
  add   r19, r18
  st    X, r19
  clr   r18                     ; (keeps C)
  adc   r18, ZERO
  sbiw  r26, D_KDT_ACC - D_KDT
  ld    r8, X+                  ; kdt (+ that carry)
  ld    r9, X+
  add   r8, r18
  adc   r9, ZERO
  ld    r18, X+                 ; bdt (D_BDT = D_KDT + 2): b2 into r12, T when its
  ld    r19, X+                 ; other bytes are 0 (b2 2^16, for INC_T_B2)
  ld    r12, X+
  ld    r20, X
  movw  r26, r6                 ; X = gyro
  movw  r6, r16                 ; p_max
  clr   r14
  clt
  or    r18, r19
  or    r18, r20
  brne  4f
  set
4:
  INC_STEP 1, 1
  INC_STEP 2, 1
  INC_STEP 3, 1
  rjmp  ni_body                 ; (which makes p_0, or p')
.size increment_body, .-increment_body


; r10-r13 |= |v| for v in a0-a3 (r6-r9 scratch)
.macro ABS_OR a0, a1, a2, a3
  movw  r6, \a0
  movw  r8, \a2
  sbrs  r9, 7
  rjmp  1f
  com   r6
  com   r7
  com   r8
  com   r9
  sec
  adc   r6, ZERO
  adc   r7, ZERO
  adc   r8, ZERO
  adc   r9, ZERO
1:
  or    r10, r6
  or    r11, r7
  or    r12, r8
  or    r13, r9
.endm


; d0:d1 = ((a >> (r - 1)) + 1) >> 1 saturated at 32767, a (a0-a2, a 17-bit value in
; (-2^16, 2^16): r is the shift that brings the largest magnitude into [2^14, 2^15))
; already shifted by r - 1: normalize_n's rounded word, of which only +2^15 saturates.
; Clobbers r31.
.macro ROUND_SAT a0, a1, a2, d0, d1
  sec
  adc   \a0, ZERO
  adc   \a1, ZERO
  adc   \a2, ZERO
  asr   \a2
  ror   \a1
  ror   \a0
  sbrc  \a2, 7
  rjmp  1f                      ; negative: the low word as it is (>= -32768)
  sbrs  \a1, 7
  rjmp  1f
  ldi   r31, 0xFF               ; 32768: 32767
  mov   \a0, r31
  ldi   r31, 0x7F
  mov   \a1, r31
1:
  movw  \d0, \a0
.endm

; direction_regs (Y = k, v0 r2-r5, v1 r6-r9, v2 r10-r13, from gradient_body): (44)
; u = (s, v) / |(s, v)| as in ahrs_fx_update: normalize_n of (s, v) (s Q29, k->s; at
; direction_regs_s already in r16-r19, with Y = k->v), then unit_tail into u. u = 0 when (s, v) = 0. All four values stay in registers: s in r16-r19, v0 r20-r23, v1 r24-r27, v2 r2-r5; the words g
; into r6-r13.
.type direction_regs, @function
direction_regs:
  adiw  r28, K_V                ; Y = k->v (ldd reaches 63 bytes)
  ldd   r16, Y+K_S-K_V
  ldd   r17, Y+K_S-K_V+1
  ldd   r18, Y+K_S-K_V+2
  ldd   r19, Y+K_S-K_V+3
direction_regs_s:               ; (the 6-DOF gradient's entry: s in r16-r19, Y = k->v)
  movw  r20, r2
  movw  r22, r4
  movw  r24, r6
  movw  r26, r8
  movw  r2, r10
  movw  r4, r12
  clr   r10
  clr   r11
  movw  r12, r10
  ABS_OR r16, r17, r18, r19
  ABS_OR r20, r21, r22, r23
  ABS_OR r24, r25, r26, r27
  ABS_OR r2, r3, r4, r5
  mov   r30, r10
  or    r30, r11
  or    r30, r12
  or    r30, r13
  brne  3f
  sbiw  r28, K_V - K_U          ; all zero: no correction, u = 0
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  st    Y+, ZERO
  ret
3:
  clr   r14                     ; r
4:
  tst   r13
  brne  5f
  mov   r30, r12
  cpi   r30, 0x80
  brlo  6f
5:
  mov   r10, r11                ; mx >= 2^23: a byte at a time
  mov   r11, r12
  mov   r12, r13
  clr   r13
  ldi   r30, 8
  add   r14, r30
  rjmp  4b
6:
  tst   r12
  brne  7f
  mov   r30, r11
  cpi   r30, 0x80
  brlo  8f
7:
  ; mx >= 2^15 (r13 = 0, r12 < 0x80): it takes 1 + the bit length of r12 right shifts
  ; to reach [2^14, 2^15), counted here without making them; then l = 0 and r > 0
  mov   r30, r12
  ldi   r31, 1
  cpi   r30, 0x10
  brlo  71f
  subi  r31, -4
  swap  r30
  andi  r30, 0x0F
71:
  cpi   r30, 0x04
  brlo  72f
  subi  r31, -2
  lsr   r30
  lsr   r30
72:
  cpi   r30, 0x02
  brlo  73f
  subi  r31, -1
  lsr   r30
73:
  add   r31, r30                ; (r30 is 0 or 1 now)
  add   r14, r31
  rjmp  18f
8:
  clr   r31                     ; l
9:
  mov   r30, r11
  cpi   r30, 0x40
  brsh  10f
  lsl   r10
  rol   r11
  inc   r31
  rjmp  9b
10:
  tst   r14
  brne  18f
  rjmp  15f
18:
  mov   r30, r14                ; r > 0 (l = 0): shift all four by r - 1, then round
  dec   r30
  ; SHR_FOUR's whole bytes first, then 5..7 bits as 3..1 to the left into a fifth byte,
  ; which is then dropped (the sign bytes in r6-r9), or up to 4 bits to the right
  SHR_FOUR_BYTES r30, r16, r17, r18, r19, r20, r21, r22, r23, r24, r25, r26, r27, r2, r3, r4, r5
  cpi   r30, 5
  brlo  74f
  subi  r30, 8
  SHL_DROP_FOUR r30, r16, r17, r18, r19, r20, r21, r22, r23, r24, r25, r26, r27, r2, r3, r4, r5, r6, r7, r8, r9
  rjmp  75f
74:
  SHR_FOUR_BITS r30, r16, r17, r18, r19, r20, r21, r22, r23, r24, r25, r26, r27, r2, r3, r4, r5
75:
  ROUND_SAT r16, r17, r18, r6, r7
  ROUND_SAT r20, r21, r22, r8, r9
  ROUND_SAT r24, r25, r26, r10, r11
  ROUND_SAT r2, r3, r4, r12, r13
  rjmp  17f
15:
  movw  r6, r16                 ; r = 0: the low words, shifted left by l
  movw  r8, r20
  movw  r10, r24
  movw  r12, r2
16:
  tst   r31
  breq  17f
  SHL_WORDS r6, r7, r8, r9, r10, r11, r12, r13
  dec   r31
  rjmp  16b
17:
  ldi   r30, 4
  mov   r14, r30
  sbiw  r28, K_V - K_U          ; Y = u
  rjmp  unit_tail
.size direction_regs, .-direction_regs

; fx_avr_fuse keeps its arguments on its own stack frame while the stages run (they use
; every register): SP+1.. holds s, k, raw, mode, the flags and the clamped flag.
#define ARG_S 1
#define ARG_K 3
#define ARG_RAW 5
#define ARG_MODE 7
#define ARG_FLAGS 8
#define ARG_CLAMPED 9
; (a word: &s->dtc[s->dt_slot], this sample's dt constants)
#define ARG_DTC 10
; the bytes of a return address (fx_avr_fuse's frame seen from a stage it called)
#if defined(__AVR_3_BYTE_PC__)
#define RET_BYTES 3
#else
#define RET_BYTES 2
#endif

; p'_i (Z+K_P+2i) = sat16(p_i + the carry of p_resid_i + round(p_i g / 2^8)), the new
; residue's offset binary to p_resid_i (normalised_increment); g in r20:r21
.macro NI_PV i
  ldd   r18, Z+K_P+2*\i
  ldd   r19, Z+K_P+2*\i+1
  MULSS r2, r3, r4, r5, r18, r19, r20, r21          ; x = p_i g
  lsl   r2                      ; bit 7: the + 128 of the rounding, as the carry in
  ldd   r6, Y+S_PRESID+2*\i
  ldd   r7, Y+S_PRESID+2*\i+1
  adc   r3, r6
  adc   r4, r7
  adc   r5, ZERO                ; t = resid_ob + y: its low word the new resid_ob
  std   Y+S_PRESID+2*\i, r3
  std   Y+S_PRESID+2*\i+1, r4
  mov   r6, r5
  lsl   r6
  sbc   r6, r6
  add   r18, r5                 ; p_i + (t >> 16)
  adc   r19, r6
  brvc  78f
  rcall sat16_sub
  movw  r18, r16
78:
  std   Z+K_P+2*\i, r18
  std   Z+K_P+2*\i+1, r19
.endm

; ni_body (Y = s, Z = k, and from increment_body the dt constants r10:r11, the clamped
; flag r14, p_max r6:r7, bdt's b2 r12 and its form in T): p made p' (normalised_increment,
; ahrs_fx.cpp) with T set, so that integrate_body makes q's Q15 copy without measuring
; |q|, else p_0 made (increment_scalar) with T clear; the clamped flag into fx_avr_fuse's
; frame (RET_BYTES above its SP: fx_avr_fuse called increment_body), then on into
; integrate_body (ni_chain), which returns to fx_avr_fuse.
.if D_NORM_BM != D_NORM_MB + 2 || D_NORM_MK != D_NORM_BM + 2
.error "ni_body reads norm_mb, norm_bm and norm_mk in a row"
.endif
.type ni_body, @function
ni_body:
  movw  r8, r10                 ; the dt constants, for integrate_body
  movw  r26, r28
  subi  r26, lo8(-(S_NORM_COUNT))
  sbci  r27, hi8(-(S_NORM_COUNT))
  ld    r18, X
  inc   r18
  cpi   r18, NORM_EVERY
  brlo  1f
  st    X, ZERO                 ; every 8th: measure |q|
  rjmp  ni_measure
1:
  st    X, r18
  movw  r26, r10
  adiw  r26, D_NORM_TOP
  ld    r18, X                  ; norm_top (0: this dt measures)
  tst   r18
  breq  ni_measure
  ; b = |p_v|^2 (units^2) in r2-r5; h = r4:r5, its high byte below norm_top, else measure
  SUMSQ3_AT K_P+2, r20, r21
  cp    r5, r18
  brlo  3f
ni_measure:                     ; p_0 (increment_scalar), |q| measured by integrate_body
  INC_STEP 0, 0
  mov   r24, r14
  clt
  rjmp  ni_chain
3:
  push  r14                     ; (the return value)
  movw  r26, r8
  adiw  r26, D_NORM_MB
  ld    r10, X+                 ; norm_mb
  ld    r11, X+
  ld    r12, X+                 ; norm_bm
  ld    r13, X+
  ld    r14, X                  ; norm_mk
  ; b0 = (u_0 norm_bm) >> 16 = -p_0 in Q24 (below 2^13 where norm_top is set) in r6:r7
  ldd   r16, Z+K_U
  ldd   r17, Z+K_U+1
  movw  r18, r12
  MULSS r24, r25, r26, r27, r16, r17, r18, r19
  movw  r6, r26
  ; B = (h norm_mb) >> 8 (Q24, < 2^14) in r10:r11
  UMUL  r24, r25, r26, r27, r4, r5, r10, r11
  mov   r10, r25
  mov   r11, r26
  ; W = (3 bh^2) >> 9 in r3, bh = B's high byte
  mul   r11, r11
  movw  r2, r0
  lsl   r0
  rol   r1
  add   r2, r0
  adc   r3, r1
  lsr   r3
  ; W0 = (bh0^2) >> 8 in r12, bh0 = b0's high byte
  mov   r16, r7
  muls  r16, r16
  mov   r12, r1
  ; Ph = (b0 B) >> 16 in r26:r27
  movw  r16, r6
  movw  r18, r10
  MULSS r24, r25, r26, r27, r16, r17, r18, r19
  ; g = b0 - B + W + W0 - ((3 Ph) >> 8) in r20:r21
  movw  r24, r26
  lsl   r24
  rol   r25
  add   r24, r26
  adc   r25, r27                ; 3 Ph
  mov   r20, r3
  clr   r21
  add   r20, r12
  adc   r21, ZERO
  mov   r22, r25
  lsl   r22
  sbc   r22, r22
  sub   r20, r25
  sbc   r21, r22
  add   r20, r6
  adc   r21, r7
  sub   r20, r10
  sbc   r21, r11
  ; p'_0 = ((-B + W - (Ph >> 7)) norm_mk + 128) >> 8
  lsl   r26
  rol   r27                     ; Ph >> 7 in r27
  mov   r16, r3
  clr   r17
  mov   r22, r27
  lsl   r22
  sbc   r22, r22
  sub   r16, r27
  sbc   r17, r22
  sub   r16, r10
  sbc   r17, r11
  mov   r22, r14
  mul   r16, r22
  movw  r2, r0
  mulsu r17, r22
  add   r3, r0
  mov   r4, r1
  adc   r4, ZERO
  ldd   r19, Y+S_PRESID+1       ; with p_resid[0]'s sigma-delta: t = resid_ob + that
  add   r2, r19                 ; 2^8, its high word p'_0, its low word the new resid_ob
  adc   r3, ZERO                ; (whose low byte stays)
  adc   r4, ZERO
  std   Y+S_PRESID+1, r2
  std   Z+K_P, r3
  std   Z+K_P+1, r4
  NI_PV 1
  NI_PV 2
  NI_PV 3
  set
  pop   r24
ni_chain:                       ; the clamped flag into fx_avr_fuse's frame, on into
  movw  r22, r30                ; integrate_body (s, k, the dt constants)
  in    r30, 0x3D
  in    r31, 0x3E
  std   Z+ARG_CLAMPED+RET_BYTES, r24
  movw  r24, r28
  movw  r20, r8
  jmp   integrate_body
.size ni_body, .-ni_body


; six bytes from the pointer register `from` to `to` (both advanced); clobbers r0, r19
.macro COPY6 from, to
  ldi   r19, 6
95:
  ld    r0, \from+
  st    \to+, r0
  dec   r19
  brne  95b
.endm
; (the same in line, for the memo's hit: at 1 kHz nine samples in ten)
.macro COPY6_INLINE from, to
  .rept 6
  ld    r0, \from+
  st    \to+, r0
  .endr
.endm
; (the field's memo in fx_avr_fuse reads the unit vector right after the counts)
.if S_MAG_UNIT != S_MAG_IN + 6
.error "AhrsFx::mag_unit_q15 must follow mag_in"
.endif

.macro ARG reg, off             ; reg = that byte of the frame (Z = SP)
  in    r30, 0x3D
  in    r31, 0x3E
  ldd   \reg, Z+\off
.endm
.macro ARGW lo, hi, off         ; lo:hi = that word of the frame
  in    r30, 0x3D
  in    r31, 0x3E
  ldd   \lo, Z+\off
  ldd   \hi, Z+\off+1
.endm
; the same with Z = SP already (after an ARG or ARGW that nothing since has moved Z from)
.macro ARGZ reg, off
  ldd   \reg, Z+\off
.endm
.macro ARGWZ lo, hi, off
  ldd   \lo, Z+\off
  ldd   \hi, Z+\off+1
.endm

; T set when lo:hi (an int16, both bytes consumed) sits at a rail: 32767 or -32768
; (saturated(), ahrs_fx.cpp)
.macro RAIL_TEST lo, hi
  subi  \hi, 0x80               ; hi ^ 0x80: 0xFF with lo 0xFF, or 0x00 with lo 0x00
  cp    \hi, \lo
  brne  1f
  subi  \lo, 0xFF
  cpi   \lo, 2
  brsh  1f
  set
1:
.endm
; T set when the int16 at X (advanced) sits at a rail
.macro RAIL
  ld    r20, X+
  ld    r21, X+
  RAIL_TEST r20, r21
.endm
; the same, the channel kept in lo:hi (an even pair; r24, r25 scratch)
.macro RAIL_KEEP lo, hi
  ld    \lo, X+
  ld    \hi, X+
  movw  r24, \lo
  RAIL_TEST r24, r25
.endm

; compare f2 (r2-r5) with the uint32 at Y+off (r20 scratch)
.macro CP_F2 off
  ldd   r20, Y+\off
  cp    r2, r20
  ldd   r20, Y+\off+1
  cpc   r3, r20
  ldd   r20, Y+\off+2
  cpc   r4, r20
  ldd   r20, Y+\off+3
  cpc   r5, r20
.endm

; uint8_t fx_avr_fuse(AhrsFx* s, const ImuRaw* raw, uint8_t flags, uint16_t dt): one whole
; ahrs_fx_update past its dt clamp (flags holds kAhrsDtClamped when dt was clamped), with
; the working set k (Work, K_SIZE bytes) in this frame. The sample's flags: saturated
; channels, the |f|^2 window, the field's validity; then initialise() when the sample
; needs it (fx_fuse_cold, the C++). Otherwise the stages, in one call (one register save
; instead of seven; no static storage): the Q15 q; with an accepted accelerometer the unit
; accelerometer, R(q) (all rows with the field, else row 2), with the field the unit field,
; the gradient terms and u; then the bias (zeta on) and increment, the integration, and
; normalize_q (fx_fuse_slow) when the series could not finish |q| = 1. Sets s->flags and
; returns them.
.global fx_avr_fuse
.type fx_avr_fuse, @function
fx_avr_fuse:
  PUSH_ALL
  in    r28, 0x3D               ; k below the saved registers: SP -= K_SIZE, k = SP + 1
  in    r29, 0x3E
  subi  r28, lo8(K_SIZE)
  sbci  r29, hi8(K_SIZE)
  in    r0, 0x3F
  cli
  out   0x3E, r29
  out   0x3F, r0
  out   0x3D, r28
  movw  r16, r18                ; from here: s r24:r25, k r22:r23, raw r20:r21, flags r18,
  mov   r18, r20                ; dt r16:r17
  movw  r20, r22
  movw  r22, r28
  subi  r22, 0xFF
  sbci  r23, 0xFF
  ; this sample's dt constants, s->dtc[dt & 3] (dt_slot); unless initialising, when that
  ; slot holds another dt's, fx_select_dt (select_dt, ahrs_fx.cpp) recomputes it
.if DT_SLOTS != 4 || DTC_SIZE * (DT_SLOTS - 1) > 255
.error "the slot's offset is one byte of (dt & 3) * DTC_SIZE"
.endif
1:
  movw  r28, r24                ; Y = s
  mov   r19, r16
  andi  r19, DT_SLOTS - 1       ; the slot
  ldi   r30, DTC_SIZE
  mul   r19, r30                ; r1:r0 = its offset, r1 = 0
  movw  r30, r24
  add   r30, r0
  adc   r31, r1
  subi  r30, lo8(-(S_DTC))
  sbci  r31, hi8(-(S_DTC))      ; Z = dtc[slot]
  ldd   r2, Z+D_DT_US
  ldd   r3, Z+D_DT_US+1
  cp    r2, r16
  cpc   r3, r17
  brne  2f
  std   Y+S_DT_SLOT, r19        ; dt's own
  rjmp  4f
2:
  ldd   r2, Y+S_FLAGS
  sbrc  r2, 0                   ; F_INIT: as it is
  rjmp  4f
  push  r18
  push  r20
  push  r21
  push  r22
  push  r23
  push  r24
  push  r25
  movw  r22, r16
  call  fx_select_dt
  pop   r25
  pop   r24
  pop   r23
  pop   r22
  pop   r21
  pop   r20
  pop   r18
  rjmp  1b
4:
  push  r31
  push  r30
  push  r1                      ; clamped
  push  r18                     ; flags
  push  r18                     ; mode
  push  r21
  push  r20
  push  r23
  push  r22
  push  r25
  push  r24
  clr   ZERO
  movw  r26, r20                ; X = raw
  movw  r10, r20                ; raw
  movw  r28, r24                ; Y = s
  ; gyro and accelerometer at a rail
  clt
  RAIL
  RAIL
  RAIL
  brtc  1f
  ori   r18, F_GYRO_SAT
1:
  clt                           ; (the accelerometer kept for |f|^2)
  RAIL_KEEP r16, r17
  RAIL_KEEP r20, r21
  RAIL_KEEP r22, r23
  ldi   r19, FUSE_ACCEL
  brtc  2f
  ori   r18, F_ACCEL_SAT
  clr   r19
2:
  ; |f|^2 in [accel_lo, accel_hi]
  movw  r30, r10                ; Z = raw
  SQSS  r2, r3, r4, r5, r16, r17
  SQACC r2, r3, r4, r5, r20, r21
  SQACC r2, r3, r4, r5, r22, r23
  CP_F2 S_ACCEL_LO
  brlo  3f                      ; f2 < lo
  CP_F2 S_ACCEL_HI
  breq  4f
  brlo  4f                      ; f2 <= hi
3:
  clr   r19
4:
  ; the field: valid and not zero
  ldd   r20, Z+RAW_MAG_VALID
  tst   r20
  breq  5f
  ANY3W r20, r21, RAW_MAG
  breq  5f
  ori   r19, FUSE_MAG
  rjmp  6f
5:
  ori   r18, F_MAG_UNUSED
6:
  ; initialise() when initialising, or unaligned with an accelerometer and a field
  ldd   r20, Y+S_FLAGS
  sbrc  r20, 0                  ; F_INIT
  rjmp  .Lcold
  andi  r20, F_UNALIGNED
  breq  7f
  cpi   r19, FUSE_ACCEL | FUSE_MAG
  breq  .Lcold
  or    r18, r20                ; (keep)
  rjmp  7f
.Lcold:
  mov   r20, r18                ; initialise(s, raw, the sample's flags, its mode)
  mov   r18, r19
  ARGW  r24, r25, ARG_S
  ARGWZ r22, r23, ARG_RAW
  clr   r1
  call  fx_fuse_cold            ; -> the flags
  rjmp  .Lout
7:
  sbrs  r19, FUSE_ACCEL_BIT
  ori   r18, F_ACCEL_REJ
  movw  r30, r28
  subi  r30, lo8(-(S_ZETA_ON))
  sbci  r31, hi8(-(S_ZETA_ON))
  ld    r20, Z
  tst   r20
  breq  8f
  ori   r19, FUSE_ZETA
8:
  in    r30, 0x3D
  in    r31, 0x3E
  std   Z+ARG_FLAGS, r18
  std   Z+ARG_MODE, r19
  sbrc  r19, FUSE_ACCEL_BIT      ; (the state keeps q's Q15 copy: s->q_q15)
  rjmp  14f
  ARGW  r26, r27, ARG_K         ; no correction: u = 0
  movw  r30, r26
  std   Z+K_U+0, ZERO
  std   Z+K_U+1, ZERO
  std   Z+K_U+2, ZERO
  std   Z+K_U+3, ZERO
  std   Z+K_U+4, ZERO
  std   Z+K_U+5, ZERO
  std   Z+K_U+6, ZERO
  std   Z+K_U+7, ZERO
  rjmp  1f
14:
  movw  r24, r10                ; raw (r10:r11 since the rails)
  adiw  r24, RAW_ACCEL
  ldi   r22, 1
  ARGW  r20, r21, ARG_K
  subi  r20, lo8(-(K_A))
  sbci  r21, hi8(-(K_A))
  set                           ; |f|^2 is still in r2-r5
  call  unit3_body              ; a = -f / |f|
  ARGW  r24, r25, ARG_K
  ldi   r22, ROWS_GRAVITY
  ARGZ  r18, ARG_MODE
  sbrc  r18, FUSE_MAG_BIT
  ldi   r22, ROWS_FIELD
  ARGWZ r20, r21, ARG_S
  subi  r20, lo8(-(S_Q15))
  sbci  r21, hi8(-(S_Q15))      ; s->q_q15
  call  rotation_body
  ARG   r18, ARG_MODE
  sbrs  r18, FUSE_MAG_BIT
  rjmp  2f
  ; m / |m| (field_unit): with dt below FIELD_MEMO_DT_US, from s->mag_unit_q15 when the
  ; counts are s->mag_in, else computed and kept there with its counts
  in    r28, 0x3D
  in    r29, 0x3E               ; Y = the frame
  ldd   r24, Y+ARG_RAW
  ldd   r25, Y+ARG_RAW+1
  adiw  r24, RAW_MAG            ; raw.mag
  ldd   r20, Y+ARG_K
  ldd   r21, Y+ARG_K+1
  subi  r20, lo8(-(K_M))
  sbci  r21, hi8(-(K_M))        ; k->m
  ldd   r30, Y+ARG_DTC
  ldd   r31, Y+ARG_DTC+1
  ldd   r18, Z+D_DT_US+1
  cpi   r18, hi8(FIELD_MEMO_DT_US)
  brsh  23f                     ; no memo
  ldd   r26, Y+ARG_S
  ldd   r27, Y+ARG_S+1
  subi  r26, lo8(-(S_MAG_IN))
  sbci  r27, hi8(-(S_MAG_IN))   ; X = s->mag_in
  movw  r30, r24                ; Z = raw.mag
  ld    r0, Z+                  ; its six bytes against mag_in's, one compare chain
  ld    r18, X+
  cp    r0, r18
  .rept 5
  ld    r0, Z+
  ld    r18, X+
  cpc   r0, r18
  .endr
  brne  21f
  movw  r30, r20                ; the same counts: k->m = s->mag_unit_q15 (at X now)
  COPY6_INLINE X, Z
  rjmp  2f
21:
  ldd   r26, Y+ARG_S            ; new counts: to s->mag_in
  ldd   r27, Y+ARG_S+1
  subi  r26, lo8(-(S_MAG_IN))
  sbci  r27, hi8(-(S_MAG_IN))
  movw  r30, r24
  COPY6 Z, X
  push  r26                     ; X = s->mag_unit_q15
  push  r27
  ldi   r22, 0
  clt
  call  unit3_body              ; k->m, Y = k->m + 6 after it
  pop   r27
  pop   r26
  sbiw  r28, 6
  COPY6 Y, X
  rjmp  2f
23:
  ldi   r22, 0
  clt
  call  unit3_body              ; m / |m|
2:
  ARGW  r24, r25, ARG_K
  ARGZ  r22, ARG_MODE
  andi  r22, FUSE_MAG
  call  gradient_body           ; and direction_regs: u
1:
  ARGW  r24, r25, ARG_S
  ARGWZ r22, r23, ARG_K
  ARGWZ r20, r21, ARG_RAW            ; gyro is at raw
  ARGZ  r18, ARG_MODE
  andi  r18, FUSE_ZETA | FUSE_ACCEL
  ARGWZ r16, r17, ARG_DTC
  call  increment_body          ; (on through ni_body into integrate_body, which returns)
  mov   r16, r24                ; 1: normalize_q must finish |q| = 1
  ARG   r24, ARG_FLAGS
  ARGZ  r25, ARG_CLAMPED
  tst   r25
  breq  1f
  ori   r24, F_DT_CLAMPED
1:
  ARGWZ r26, r27, ARG_S
  adiw  r26, S_FLAGS
  st    X, r24                  ; s->flags
  tst   r16
  breq  .Lout
  push  r24
  ARGW  r24, r25, ARG_S+1       ; (SP one lower for the push)
  clr   r1
  call  fx_fuse_slow            ; normalize_q(s->q_q30)
  pop   r24
.Lout:
  in    r28, 0x3D               ; the frame's 11 bytes and k off the stack (POP_ALL
  in    r29, 0x3E               ; restores Y)
  subi  r28, lo8(-(11 + K_SIZE))
  sbci  r29, hi8(-(11 + K_SIZE))
  in    r0, 0x3F
  cli                           ; SP's two halves written as avr-gcc's epilogues do: SREG
  out   0x3E, r29               ; back between them, its I taking effect one instruction
  out   0x3F, r0                ; later
  out   0x3D, r28
  clr   r1
  POP_ALL
  ret
.size fx_avr_fuse, .-fx_avr_fuse


; r24-r27 = mulhi_u32_u16(r18-r21, r22:r23) (fx_math.cpp): floor(a b / 2^16), the bytes 2..5
; of the 48-bit product. Clobbers r0, r30, r31; r1 = 0 on return.
.type mulhi_uu, @function
mulhi_uu:
  clr   r30
  mul   r18, r22                ; a0 b0: bytes 0, 1
  mov   r31, r1
  clr   r24
  clr   r25
  clr   r26
  clr   r27
  mul   r18, r23                ; a0 b1: bytes 1, 2
  add   r31, r0
  adc   r24, r1
  mul   r19, r22                ; a1 b0
  add   r31, r0
  adc   r24, r1
  adc   r25, r30
  mul   r19, r23                ; a1 b1: bytes 2, 3
  add   r24, r0
  adc   r25, r1
  adc   r26, r30
  mul   r20, r22                ; a2 b0
  add   r24, r0
  adc   r25, r1
  adc   r26, r30
  mul   r20, r23                ; a2 b1: bytes 3, 4
  add   r25, r0
  adc   r26, r1
  adc   r27, r30
  mul   r21, r22                ; a3 b0
  add   r25, r0
  adc   r26, r1
  adc   r27, r30
  mul   r21, r23                ; a3 b1: bytes 4, 5
  add   r26, r0
  adc   r27, r1
  clr   r1
  ret
.size mulhi_uu, .-mulhi_uu

; r18-r21 = the uint32 at s (r16:r17) + off, then r24-r27 = mulhi_uu of it and dt
; (r22:r23)
.macro MULHI_DT off
  movw  r30, r16
  subi  r30, lo8(-(\off))
  sbci  r31, hi8(-(\off))
  ld    r18, Z+
  ld    r19, Z+
  ld    r20, Z+
  ld    r21, Z
  rcall mulhi_uu
.endm
; the uint32 r24-r27 to Y+off
.macro ST32 off
  std   Y+\off, r24
  std   Y+\off+1, r25
  std   Y+\off+2, r26
  std   Y+\off+3, r27
.endm

; void fx_avr_dt_changed(const AhrsFx* s, AhrsFxDt* d, uint16_t dt): dt_changed
; (ahrs_fx.cpp). Y = d, s in r16:r17.
.global fx_avr_dt_changed
.type fx_avr_dt_changed, @function
fx_avr_dt_changed:
  push  r16
  push  r17
  push  r28
  push  r29
  movw  r16, r24
  movw  r28, r22
  movw  r22, r20                ; dt
  std   Y+D_DT_US, r22
  std   Y+D_DT_US+1, r23
  MULHI_DT S_GYRO_US            ; k0 = rpc dt 2^45
  clr   r20                     ; sh = the bit length of k0's high word
  mov   r21, r27
  tst   r21
  breq  1f
  ldi   r20, 8
  rjmp  2f
1:
  mov   r21, r26
2:
  tst   r21
  breq  3f
  lsr   r21
  inc   r20
  rjmp  2b
3:
  ldi   r21, 15
  sub   r21, r20
  std   Y+D_OUT_SHIFT, r21  ; out_shift = 15 - sh
  clr   r21                     ; kdt = k0 >> sh, whole bytes first, and its next 8 bits
4:                              ; (k0 2^8 >> sh) in r21
  cpi   r20, 8
  brlo  5f
  mov   r21, r24
  mov   r24, r25
  mov   r25, r26
  mov   r26, r27
  subi  r20, 8
  rjmp  4b
5:
  tst   r20
  breq  6f
  lsr   r26
  ror   r25
  ror   r24
  ror   r21
  dec   r20
  rjmp  5b
6:
  std   Y+D_KDT, r24
  std   Y+D_KDT+1, r25
  mov   r20, r24                ; kdt_frac: 0 when kdt = 0xFFFF (kdt + 1 must fit)
  and   r20, r25
  cpi   r20, 0xFF
  brne  61f
  clr   r21
61:
  std   Y+D_KDT_FRAC, r21
  ldi   r20, 0x80
  std   Y+D_KDT_ACC, r20        ; kdt_acc
  MULHI_DT S_BETA_US    ; bdt = (beta_us dt >> 16) << (16 - sh), mod 2^32
  ldd   r20, Y+D_OUT_SHIFT
  inc   r20                     ; 16 - sh
7:
  cpi   r20, 8
  brlo  8f
  mov   r27, r26
  mov   r26, r25
  mov   r25, r24
  clr   r24
  subi  r20, 8
  rjmp  7b
8:
  tst   r20
  breq  9f
  SHL32 r24, r25, r26, r27
  dec   r20
  rjmp  8b
9:
  tst   r27                     ; in [2^23, 2^24): rounded to a multiple of 2^16
  brne  13f
  sbrs  r26, 7
  rjmp  13f
  subi  r25, 0x80
  sbci  r26, 0xFF
  sbci  r27, 0xFF               ; (+ 2^15, as - 0xFFFF8000)
  clr   r24
  clr   r25
13:
  ST32  D_BDT
  MULHI_DT S_ZETA_US    ; zdt = (zeta_us dt >> 16) << 3, the gain of a batch's sum
  SHL32 r24, r25, r26, r27
  SHL32 r24, r25, r26, r27
  SHL32 r24, r25, r26, r27
  ST32  D_ZDT
  ; out_round = out_shift > 0 ? 1 << (out_shift - 1) : 0; p_max = 32767, or for
  ; out_shift 0, -1 (sh 15, 16) 1 << (29 - sh) = 0x4000, 0x2000
  ldd   r20, Y+D_OUT_SHIFT
  clr   r24
  clr   r25
  movw  r26, r24
  ldi   r22, 0xFF
  ldi   r23, 0x7F
  cpi   r20, 1
  brge  11f
  ldi   r22, 0x00
  ldi   r23, 0x40
  tst   r20
  breq  12f
  ldi   r23, 0x20
  rjmp  12f
11:
  ldi   r24, 1
10:
  dec   r20
  breq  12f
  lsl   r24
  rol   r25
  rjmp  10b
12:
  ST32  D_OUT_ROUND
  std   Y+D_P_MAX, r22
  std   Y+D_P_MAX+1, r23
  ; normalised_increment's constants for k = out_shift in [4, 7] (else 0): norm_mb =
  ; 2^(17 - 2k), norm_bm = b2 2^(9 - k) (bdt = b2 2^16), norm_mk = 2^(k - 1), norm_top =
  ; 2^(2k - 3), or 0xFF from k = 6 on, or 0 unless bdt has that form and norm_bm < 2^14
  ldd   r20, Y+D_OUT_SHIFT
  clr   r18
  clr   r19
  clr   r22
  clr   r23
  clr   r25
  clr   r26
  cpi   r20, 4
  brlt  16f
  cpi   r20, 8
  brge  16f
  ldi   r25, 8                  ; norm_mk = 2^(k - 1): 8 << (k - 4)
  ldi   r26, 0x20               ; norm_top = 2^(2k - 3): 2^5 << 2 (k - 4)
  ldi   r23, 0x02               ; norm_mb = 2^(17 - 2k): 2^9 >> 2 (k - 4)
  ldd   r19, Y+D_BDT+2
  lsr   r19
  ror   r18
  lsr   r19
  ror   r18
  lsr   r19
  ror   r18                     ; norm_bm = b2 2^(9 - k): b2 2^5 >> (k - 4)
  mov   r21, r20
14:
  cpi   r21, 4
  breq  15f
  lsl   r25
  lsl   r26
  lsl   r26
  lsr   r23
  ror   r22
  lsr   r23
  ror   r22
  lsr   r19
  ror   r18
  dec   r21
  rjmp  14b
15:
  cpi   r20, 6
  brlt  17f
  ldi   r26, 0xFF
17:
  ldd   r0, Y+D_BDT
  ldd   r21, Y+D_BDT+1
  or    r0, r21
  ldd   r21, Y+D_BDT+3
  or    r0, r21
  brne  18f                     ; bdt not b2 2^16
  cpi   r19, 0x40
  brlo  16f
18:
  clr   r26
16:
  std   Y+D_NORM_MB, r22
  std   Y+D_NORM_MB+1, r23
  std   Y+D_NORM_BM, r18
  std   Y+D_NORM_BM+1, r19
  std   Y+D_NORM_MK, r25
  std   Y+D_NORM_TOP, r26
  pop   r29
  pop   r28
  pop   r17
  pop   r16
  ret
.size fx_avr_dt_changed, .-fx_avr_dt_changed
