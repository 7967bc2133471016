"""Executive level: the conversion layer's contract, shared by simulator and hardware."""
