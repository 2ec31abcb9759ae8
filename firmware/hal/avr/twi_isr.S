; The TWI interrupt (ATmega328P datasheet 22.6-22.7, status codes Tables 22-3 and 22-4; the
; same on the ATmega2560, chapter 24). The states of a transfer that only move it on are
; handled here: START and repeated START (send SLA+R/W), SLA+W or a data byte acknowledged
; (send the next register byte, or turn to reading with a repeated START), SLA+R
; acknowledged (ACK all but the last byte), a data byte received and acknowledged (store
; it), and the last byte received (store it, end the read with a STOP, and a prefetch
; slot's with it). Every other status (NACKs, errors, the end of a write, a read that
; turns to the second burst) goes to fx_twi_event (twi.cpp), the C state machine, called
; with the registers a C function may clobber saved. So a sample's reads call no C at
; all, but one in rate / 100 for the AK8963's turn.
;
; A received byte, ~13 of the 18 interrupts of a sample's read, comes first and changes no
; flag: TWSR compared by cpse (TWPS is 0, twi.cpp, so TWSR is the status), the pointer in
; GPIOR1/GPIOR2 (twi_isr.h), the last byte found by cpse against its address's low byte.
; So SREG is not saved, three registers are, and the byte costs 36 cycles from the vector's
; jump to reti (was 55). The other states save SREG and compare as usual.

#include <avr/io.h>
#include "hal/avr/twi_isr.h"

#define RUN (_BV(TWINT) | _BV(TWEN) | _BV(TWIE))
#define X fx_twi_xfer

.global TWI_vect
.type TWI_vect, @function
TWI_vect:
  push  r24
  push  r30
  lds   r24, _SFR_MEM_ADDR(TWSR)
  ldi   r30, 0x50               ; TW_MR_DATA_ACK
  cpse  r24, r30
  rjmp  .Lother
                                ; *p++ = TWDR; NACK the next byte if it is the last
  push  r31
  in    r30, _SFR_IO_ADDR(GPIOR1)
  in    r31, _SFR_IO_ADDR(GPIOR2)
  lds   r24, _SFR_MEM_ADDR(TWDR)
  st    Z+, r24
  out   _SFR_IO_ADDR(GPIOR1), r30
  out   _SFR_IO_ADDR(GPIOR2), r31
  lds   r31, X + TWI_X_LAST
  ldi   r24, RUN
  cpse  r30, r31                ; (a read is at most 255 bytes: the low byte tells)
  ldi   r24, RUN | _BV(TWEA)
  sts   _SFR_MEM_ADDR(TWCR), r24
  pop   r31
  pop   r30
  pop   r24
  reti

.Lother:                        ; the rarer states: SREG saved (through r30)
  in    r30, _SFR_IO_ADDR(SREG)
  push  r30
  cpi   r24, 0x08               ; TW_START
  breq  .Lsla
  cpi   r24, 0x10               ; TW_REP_START
  breq  .Lsla
  cpi   r24, 0x18               ; TW_MT_SLA_ACK
  breq  .Ltx
  cpi   r24, 0x28               ; TW_MT_DATA_ACK
  breq  .Ltx
  cpi   r24, 0x40               ; TW_MR_SLA_ACK
  breq  .Lmr_sla
  cpi   r24, 0x58               ; TW_MR_DATA_NACK
  breq  1f
  rjmp  .Lslow
1:
  rjmp  .Llast

.Lsla:                          ; SLA+W first; after the register byte(s) SLA+R
  lds   r24, X + TWI_X_SLA
  sts   _SFR_MEM_ADDR(TWDR), r24
  ldi   r24, RUN
  rjmp  .Lset

.Lmr_sla:                       ; ACK every byte but the last, so the slave lets go of SDA
  in    r30, _SFR_IO_ADDR(GPIOR1)
  lds   r24, X + TWI_X_LAST
  cp    r30, r24
  ldi   r24, RUN | _BV(TWEA)    ; (ldi leaves the flags alone)
  brne  .Lset
  ldi   r24, RUN
.Lset:
  sts   _SFR_MEM_ADDR(TWCR), r24
.Lout:
  pop   r30
  out   _SFR_IO_ADDR(SREG), r30
  pop   r30
  pop   r24
  reti

.Ltx:                           ; the next register byte, or the turn to reading
  push  r25
  push  r31
  lds   r24, X + TWI_X_INDEX
  lds   r25, X + TWI_X_NTX
  cp    r24, r25
  brsh  1f
  lds   r30, X + TWI_X_TX
  lds   r31, X + TWI_X_TX + 1
  add   r30, r24
  brcc  2f
  inc   r31                     ; (r1 need not be 0 here: no adc with it)
2:
  ld    r25, Z
  sts   _SFR_MEM_ADDR(TWDR), r25
  inc   r24
  sts   X + TWI_X_INDEX, r24
  ldi   r24, RUN
  rjmp  .Lset3
1:
  lds   r24, X + TWI_X_NRX
  tst   r24
  breq  3f                      ; a write has ended: the C finishes it
  lds   r24, X + TWI_X_SLA
  ori   r24, 1                  ; TW_READ
  sts   X + TWI_X_SLA, r24
  ldi   r24, RUN | _BV(TWSTA)   ; repeated START
.Lset3:                         ; (r25, r31 saved)
  sts   _SFR_MEM_ADDR(TWCR), r24
  pop   r31
  pop   r25
  rjmp  .Lout
3:
  pop   r31
  pop   r25

.Lslow:                         ; fx_twi_event(), an ordinary C function: the registers
  push  r0                      ; it may clobber are saved around the call (r24 and r30
  push  r1                      ; already are)
  push  r18
  push  r19
  push  r20
  push  r21
  push  r22
  push  r23
  push  r25
  push  r26
  push  r27
  push  r31
  clr   r1
  call  fx_twi_event
  pop   r31
  pop   r27
  pop   r26
  pop   r25
  pop   r23
  pop   r22
  pop   r21
  pop   r20
  pop   r19
  pop   r18
  pop   r1
  pop   r0
  rjmp  .Lout

.Llast:                         ; the last byte, NACKed: the read ends here with a STOP
  push  r31                     ; (twi.cpp's finish(kOk, true) and slot_ended(kOk))
  in    r30, _SFR_IO_ADDR(GPIOR1)
  in    r31, _SFR_IO_ADDR(GPIOR2)
  lds   r24, _SFR_MEM_ADDR(TWDR)
  st    Z, r24
  lds   r24, fx_twi_pf + PF_RUN
  cpi   r24, 0xFF
  breq  5f                      ; a blocking transfer's
  ldi   r30, lo8(fx_twi_pf + PF_SLOT)   ; a prefetch slot's: Z the slot
  ldi   r31, hi8(fx_twi_pf + PF_SLOT)
  sbrc  r24, 0
  adiw  r30, PF_SLOT_SIZE
  lds   r24, fx_twi_pf + PF_IN_SECOND
  tst   r24
  brne  6f
  ldd   r24, Z + S_SECOND
  tst   r24
  brne  7f                      ; the second burst follows: the C starts it
  std   Z + S_RESULT, r24       ; (kOk: 0)
  rjmp  8f
6:
  ldi   r24, 0
  std   Z + S_RESULT_2, r24     ; the second burst's (the first's stands)
8:
  ldi   r24, S_ENDED
  st    Z, r24
  ldi   r24, 0xFF
  sts   fx_twi_pf + PF_RUN, r24
  ldi   r24, 1                  ; for collect() (hal/avr/clock.h, wake_main)
  sts   fx_wake, r24
5:
  ldi   r24, 0                  ; kOk
  sts   X + TWI_X_RESULT, r24
  ldi   r24, 1
  sts   X + TWI_X_DONE, r24
  ldi   r24, _BV(TWINT) | _BV(TWEN) | _BV(TWSTO)
  sts   _SFR_MEM_ADDR(TWCR), r24
  pop   r31
  rjmp  .Lout
7:
  pop   r31
  rjmp  .Lslow

.size TWI_vect, .-TWI_vect
