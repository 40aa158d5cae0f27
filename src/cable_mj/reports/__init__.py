"""The report layer: the study and its parts (ladder, tracking, scale), the sweep over seeds and
its statistics, figures and videos. Reports read methods and environments; nothing below reads
a report."""
