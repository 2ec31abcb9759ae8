; The microsecond clock's read (clock.h, micros()), which the data-ready interrupt
; (drdy_isr.S) makes too, to stamp a sample: Timer1 at 2 ticks a microsecond and its
; overflow count (clock.cpp), so the time is (overflows << 15) | (TCNT1 >> 1).

#include <avr/io.h>

; uint32_t fx_micros(void): micros(), with interrupts on or off.
.global fx_micros
.type fx_micros, @function
fx_micros:
  in    r0, _SFR_IO_ADDR(SREG)
  cli
  rcall fx_clock_us
  out   _SFR_IO_ADDR(SREG), r0
  ret
.size fx_micros, . - fx_micros

; fx_clock_us (interrupts off): r22-r25 = the time in microseconds. An overflow that
; happened after interrupts went off is pending in TOV1, not yet counted: with TCNT1 small
; the timer has wrapped, and it counts. Then ovf's low three bytes and TCNT1 as one 40-bit
; value shifted right once, the low 32 bits the microseconds. Clobbers r26, r27.
.global fx_clock_us
.type fx_clock_us, @function
fx_clock_us:
  lds   r24, fx_timer1_ovf
  lds   r25, fx_timer1_ovf + 1
  lds   r26, fx_timer1_ovf + 2
  lds   r22, _SFR_MEM_ADDR(TCNT1L)  ; (low byte first: it latches the high one)
  lds   r23, _SFR_MEM_ADDR(TCNT1H)
  sbis  _SFR_IO_ADDR(TIFR1), TOV1
  rjmp  1f
  sbrc  r23, 7
  rjmp  1f
  subi  r24, 0xFF
  sbci  r25, 0xFF
  sbci  r26, 0xFF
1:
  lsr   r26
  ror   r25
  ror   r24
  ror   r23
  ror   r22
  ret
.size fx_clock_us, . - fx_clock_us
