"""The paper and the designs reproduced: runs/REPORT.md and the certificates of docs/design.md, with the certified values they compare against (data/)."""
