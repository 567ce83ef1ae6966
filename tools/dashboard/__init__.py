"""The dashboard listener: shows the ECU's lamp, corner health, DTCs and bus statistics."""
