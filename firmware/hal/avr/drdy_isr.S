; The data-ready interrupt (the MPU-9250's INT on INT0 of the Uno, INT4 of the Mega;
; board.h): counts it, stamps it with the microsecond clock and kicks the armed prefetch
; (hal/avr/twi.h): the sample's burst read starts here, in the kick's slot, unless
;   - a read is still on the wire (the bus is late; the main loop is woken to look at its
;     budget) or a slot is pending, or the kick's slot waits to be collected: this sample
;     is lost, and the main loop counts it from the gap in the counts;
;   - a blocking transfer owns the bus: the slot is left pending, for it to start at its end;
;   - the previous transfer's STOP is still on the wire: pending too, the main loop woken
;     to start it.
; The steps that start a slot are fx_twi_start_slot, below, which twi.cpp calls too for a
; pending slot. Ten registers saved (avr-gcc's ISR saved 19 around its calls of micros(),
; start_slot(), ticks() and start()): at 1 kHz on the Uno ~245 cycles a sample, the
; interrupt ~150 with its clock read and the start ~95, where they took ~338.

#include <avr/io.h>
#include "hal/avr/board.h"
#include "hal/avr/twi_isr.h"

#define RUN (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))
#define X fx_twi_xfer

; Z = &fx_twi_pf.slot[r23] (r23 0 or 1; Y = fx_twi_pf), in the same cycles for either
; slot, so that the data-ready interrupt reads the clock at the same point after the
; interrupt for both (a cycle apart, the two slots' stamps straddled a microsecond now and
; then, every other sample). Clobbers r22.
.macro SLOT_Z
  movw  r30, r28
  adiw  r30, PF_SLOT
  mov   r22, r23
  neg   r22
  andi  r22, PF_SLOT_SIZE
  add   r30, r22
  ldi   r22, 0
  adc   r31, r22
.endm

.global FX_DRDY_VECT
.type FX_DRDY_VECT, @function
FX_DRDY_VECT:
  push  r24
  in    r24, _SFR_IO_ADDR(SREG)
  push  r24
  push  r22
  push  r23
  push  r25
  push  r26
  push  r27
  push  r28
  push  r29
  push  r30
  push  r31
  lds   r24, fx_drdy_n          ; ++count (subtracting -1: r1 may not be 0 here)
  lds   r25, fx_drdy_n + 1
  subi  r24, 0xFF
  sbci  r25, 0xFF
  sts   fx_drdy_n, r24
  sts   fx_drdy_n + 1, r25
  ldi   r28, lo8(fx_twi_pf)     ; Y: the prefetch
  ldi   r29, hi8(fx_twi_pf)
  ldd   r30, Y + PF_ARMED
  tst   r30
  breq  .Lout
  ldd   r30, Y + PF_RUN
  cpi   r30, 0xFF
  brne  .Lwake                  ; still on the wire a whole period later: maybe stuck
  ldd   r30, Y + PF_SLOT + S_STATE
  cpi   r30, S_PENDING
  breq  .Lout
  ldd   r30, Y + PF_SLOT + PF_SLOT_SIZE + S_STATE
  cpi   r30, S_PENDING
  breq  .Lout
  rjmp  .Lkick
.Lwake:                         ; the main loop has work (hal/avr/clock.h, wake_main)
  ldi   r24, 1
  sts   fx_wake, r24
.Lout:
  pop   r31
  pop   r30
  pop   r29
  pop   r28
  pop   r27
  pop   r26
  pop   r25
  pop   r23
  pop   r22
  pop   r24
  out   _SFR_IO_ADDR(SREG), r24
  pop   r24
  reti

.Lkick:
  ldd   r23, Y + PF_KICK        ; Z: the kick's slot
  SLOT_Z
  ld    r22, Z
  tst   r22                     ; kFree?
  brne  .Lout
  std   Z + S_DRDY_COUNT, r24
  std   Z + S_DRDY_COUNT + 1, r25
  call  fx_clock_us             ; the time (clock_us.S; interrupts are off)
  std   Z + S_DRDY_T, r22
  std   Z + S_DRDY_T + 1, r23
  std   Z + S_DRDY_T + 2, r24
  std   Z + S_DRDY_T + 3, r25
  ldi   r24, S_PENDING
  st    Z, r24
  ldd   r23, Y + PF_KICK        ; the next data-ready uses the other slot
  ldi   r24, 1
  eor   r24, r23
  std   Y + PF_KICK, r24
  lds   r24, fx_twi_blocking
  tst   r24
  brne  .Lout                   ; the blocking transfer starts it when it ends
  rcall .Lstart_slot
  sbrs  r24, 0
  rjmp  .Lwake                  ; a STOP on the wire: the main loop starts it
  rjmp  .Lout
.size FX_DRDY_VECT, . - FX_DRDY_VECT

; bool fx_twi_start_slot(uint8_t i) (twi.cpp, interrupts off): the pending slot i onto the
; wire, the second burst with it if asked; false, leaving it pending, while the previous
; transfer's STOP is still being sent. The C entry of the data-ready ISR's steps below.
.global fx_twi_start_slot
.type fx_twi_start_slot, @function
fx_twi_start_slot:
  push  r28
  push  r29
  ldi   r28, lo8(fx_twi_pf)
  ldi   r29, hi8(fx_twi_pf)
  mov   r23, r24
  SLOT_Z
  rcall .Lstart_slot
  pop   r29
  pop   r28
  ret

.Lstart_slot:                   ; Y: the prefetch; Z: slot r23. r24: started. Uses r22-r27.
  lds   r24, _SFR_MEM_ADDR(TWCR)
  sbrs  r24, TWSTO
  rjmp  4f
  ldi   r24, 0
  ret
4:
  ldi   r25, 0
  ldd   r24, Y + PF_CHAIN
  std   Z + S_SECOND, r24
  std   Y + PF_CHAIN, r25
  std   Y + PF_IN_SECOND, r25
  ldi   r26, BUS_ERROR
  std   Z + S_RESULT_2, r26
  ldi   r26, S_RUNNING
  st    Z, r26
  ldd   r26, Y + PF_BUDGET_1
  ldd   r27, Y + PF_BUDGET_1 + 1
  tst   r24
  breq  3f
  ldd   r26, Y + PF_BUDGET_2
  ldd   r27, Y + PF_BUDGET_2 + 1
3:
  std   Y + PF_BUDGET, r26
  std   Y + PF_BUDGET + 1, r27
  std   Y + PF_RUN, r23
  lds   r26, _SFR_MEM_ADDR(TCNT1L)
  lds   r27, _SFR_MEM_ADDR(TCNT1H)
  std   Y + PF_T0, r26
  std   Y + PF_T0 + 1, r27
  ; SLA+W, the register byte, then the burst into the slot's bytes
  ldd   r24, Y + PF_SLA7
  lsl   r24
  ldi   r22, lo8(fx_twi_pf + PF_REG)
  ldi   r23, hi8(fx_twi_pf + PF_REG)
  ldi   r25, 1
  adiw  r30, S_BYTES
  ldd   r26, Y + PF_N
  rcall .Lstart_xfer
  ldi   r24, 1
  ret
.size fx_twi_start_slot, . - fx_twi_start_slot

; void fx_twi_start(uint8_t addr7, const uint8_t* tx, uint8_t ntx, uint8_t* rx, uint8_t nrx)
; (twi.cpp's start(), interrupts off): a transfer onto the idle bus, no STOP still on the
; wire: SLA+W when there are bytes to send (then a repeated START to read), else SLA+R.
; The C entry of .Lstart_xfer, which the prefetch's start above uses too.
.global fx_twi_start
.type fx_twi_start, @function
fx_twi_start:
  lsl   r24
  tst   r20
  brne  1f
  ori   r24, 1                  ; TW_READ
1:
  mov   r25, r20
  movw  r30, r18
  mov   r26, r16
; (r24 SLA+R/W, r22:r23 tx, r25 ntx, Z rx, r26 nrx; clobbers r26, r27)
.Lstart_xfer:
  sts   X + TWI_X_SLA, r24
  sts   X + TWI_X_TX, r22
  sts   X + TWI_X_TX + 1, r23
  sts   X + TWI_X_NTX, r25
  out   _SFR_IO_ADDR(GPIOR1), r30
  out   _SFR_IO_ADDR(GPIOR2), r31
  sts   X + TWI_X_NRX, r26
  add   r26, r30
  dec   r26
  sts   X + TWI_X_LAST, r26     ; the low byte of the last byte's address
  ldi   r27, 0
  sts   X + TWI_X_INDEX, r27
  sts   X + TWI_X_DONE, r27
  ldi   r27, BUS_ERROR
  sts   X + TWI_X_RESULT, r27
  ldi   r27, RUN | _BV(TWSTA)
  sts   _SFR_MEM_ADDR(TWCR), r27
  ret
.size fx_twi_start, . - fx_twi_start
